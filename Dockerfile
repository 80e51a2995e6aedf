# One image for every service of docker-compose.yml: the frobot package with the FMUs built in.
# Two stages: the FMUs are compiled in `builder` (cmake, make, gcc); the image that runs has the
# installed package and the FMUs, no compiler. BASE_IMAGE is any Python 3.10+ image on Debian
# with python3 on PATH: python:3.11-slim by default, or a local one where no registry is
# reachable (tests/make_base_image.sh).
ARG BASE_IMAGE=python:3.11-slim

FROM ${BASE_IMAGE} AS builder
# Python's headers for the C codec (controllers/_codec.c): python:3.11-slim has its own; Debian's
# python3 (the local base image, tests/make_base_image.sh) has them in python3-dev
RUN apt-get update && apt-get install -y --no-install-recommends cmake make gcc libc6-dev \
    && if ! python3 -c 'import os, sys, sysconfig; sys.exit(not os.path.exists(sysconfig.get_paths()["include"] + "/Python.h"))'; \
       then apt-get install -y --no-install-recommends python3-dev; fi \
    && rm -rf /var/lib/apt/lists/*
RUN python3 -m venv /opt/venv
ENV PATH=/opt/venv/bin:$PATH
WORKDIR /src
COPY pyproject.toml setup.py README.md ./
COPY plant plant
COPY bridge bridge
COPY controllers controllers
COPY bench bench
# setup.py builds the C codec (controllers/_codec.c); the image that runs needs no headers.
# fmpy requires PyPI's cmake (90 MB) for compiling FMUs from source, which it never does here:
# out of the venv, so Debian's cmake builds ours and the image that runs has none
RUN pip install --no-cache-dir . && pip uninstall --yes --quiet cmake && frobot plant build --out /opt/fmu

FROM ${BASE_IMAGE}
COPY --from=builder /opt/venv /opt/venv
COPY --from=builder /opt/fmu /opt/fmu
ENV PATH=/opt/venv/bin:$PATH FROBOT_FMU_DIR=/opt/fmu
WORKDIR /opt/frobot
COPY scenarios scenarios
ENTRYPOINT ["frobot"]
