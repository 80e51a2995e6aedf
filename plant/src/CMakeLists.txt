# Builds the FroBot model twice from the same model sources: once with the FMI 3.0 glue,
# once with the FMI 2.0 glue. GEN_DIR holds the generated variables.h, FMI_HEADERS the
# standard FMI headers (fmpy ships them). Driven by plant/build.py.
cmake_minimum_required(VERSION 3.16)
project(FroBot C)

set(CMAKE_C_STANDARD 99)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
# Only the FMI functions are exported (the FMI headers mark them visible).
set(CMAKE_C_VISIBILITY_PRESET hidden)
if(NOT CMAKE_C_FLAGS)
  # -fno-math-errno: the model never reads errno, and without it sqrt and friends cannot be
  # inlined or shared between calls (same results, ~5 % faster steps)
  set(CMAKE_C_FLAGS "-Wall -Wextra -Wno-unused-parameter -fno-math-errno")
endif()

set(MODEL_SOURCES model.c ccd.c water.c instance.c)

foreach(version 3 2)
  add_library(frobot_fmi${version} SHARED ${MODEL_SOURCES} fmi${version}.c)
  target_include_directories(frobot_fmi${version} PRIVATE ${GEN_DIR} ${FMI_HEADERS} ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(frobot_fmi${version} m)
endforeach()
