# One service per process: a Zenoh router, the plant (the bridge) and one service per
# controller role, all from the one image (Dockerfile). Choose the scenario and the
# implementations with variables; results land in ./results/<RUN_ID> (default compose).
# The plant's exit code is the run's verdict (0 every check passed, 1 a check failed or a fault
# ended the run, 2 bad input):
#
#   docker-compose build                      # BASE_IMAGE=frobot-base:bookworm where no registry answers
#   docker-compose up --exit-code-from plant  # scenarios/land/constant_swing.yaml
#   SCENARIO=scenarios/land/figure8.yaml docker-compose --profile land up --exit-code-from plant
#   SCENARIO=scenarios/water/straight.yaml docker-compose --profile water up --exit-code-from plant
#   SCENARIO=scenarios/land/figure8.yaml docker-compose --profile land-host up --exit-code-from plant-land plant-land land
#
# Profiles: the motor controller always runs; `land` adds speed and steering, `water` adds fins
# (start the roles your scenario names; the plant waits for exactly those). `land-host`: the land
# controllers (motor, speed, steering) in one container, one process and one Zenoh session (a
# controller host, docs/cosim.md), with a plant of its own that says so to the scenario; name the
# two services, so the motor service does not start as well. Results as with `land`, byte for byte.
x-frobot: &frobot
  image: frobot:latest
  build:
    context: .
    args:
      BASE_IMAGE: ${BASE_IMAGE:-python:3.11-slim}
  environment:
    FROBOT_HOST: ${FROBOT_HOST:-compose}
  restart: "no"

services:
  router:
    <<: *frobot
    command: ["router", "--listen", "tcp/0.0.0.0:7447"]

  plant:
    <<: *frobot
    depends_on: [router]
    volumes: ["./results:/results"]
    # any container's exit stops the rest (--exit-code-from): the plant, PID 1 with no SIGTERM
    # handler, ignores that SIGTERM and finishes writing its results within this grace period
    stop_grace_period: 30s
    command: ["bridge", "${SCENARIO:-scenarios/land/constant_swing.yaml}", "--run-id", "${RUN_ID:-compose}",
              "--connect", "tcp/router:7447", "--out", "/results/${RUN_ID:-compose}"]

  motor:
    <<: *frobot
    depends_on: [router]
    command: ["controller", "motor", "--impl", "${MOTOR_IMPL:-pid}", "--run-id", "${RUN_ID:-compose}",
              "--connect", "tcp/router:7447"]

  speed:
    <<: *frobot
    profiles: [land]
    depends_on: [router]
    command: ["controller", "speed", "--impl", "${SPEED_IMPL:-fuzzy_pid}", "--run-id", "${RUN_ID:-compose}",
              "--connect", "tcp/router:7447"]

  steering:
    <<: *frobot
    profiles: [land]
    depends_on: [router]
    command: ["controller", "steering", "--impl", "${STEERING_IMPL:-ccd_pd}", "--run-id", "${RUN_ID:-compose}",
              "--connect", "tcp/router:7447"]

  fins:
    <<: *frobot
    profiles: [water]
    depends_on: [router]
    command: ["controller", "fins", "--impl", "${FINS_IMPL:-pid}", "--run-id", "${RUN_ID:-compose}",
              "--connect", "tcp/router:7447"]

  plant-land:
    <<: *frobot
    profiles: [land-host]
    depends_on: [router]
    volumes: ["./results:/results"]
    stop_grace_period: 30s
    command: ["bridge", "${SCENARIO:-scenarios/land/figure8.yaml}", "--run-id", "${RUN_ID:-compose}",
              "--connect", "tcp/router:7447", "--out", "/results/${RUN_ID:-compose}",
              "--set", "controllers.motor.host=land", "--set", "controllers.speed.host=land",
              "--set", "controllers.steering.host=land"]

  land:
    <<: *frobot
    profiles: [land-host]
    depends_on: [router]
    command: ["controller", "motor,speed,steering",
              "--impl", "${MOTOR_IMPL:-pid},${SPEED_IMPL:-fuzzy_pid},${STEERING_IMPL:-ccd_pd}",
              "--run-id", "${RUN_ID:-compose}", "--connect", "tcp/router:7447"]

  # Profile `sweep`: a Dask cluster for `frobot sweep --cluster tcp://localhost:8786` (README,
  # "Sweeps on a cluster"). The workers need no shared folder: each point's files come back to
  # the client. DASK_WORKERS processes per worker container, one thread each.
  dask-scheduler:
    <<: *frobot
    profiles: [sweep]
    entrypoint: ["dask"]
    command: ["scheduler", "--host", "0.0.0.0", "--port", "8786", "--no-dashboard"]
    ports: ["${DASK_SCHEDULER_PORT:-8786}:8786"]

  dask-worker:
    <<: *frobot
    profiles: [sweep]
    depends_on: [dask-scheduler]
    entrypoint: ["dask"]
    command: ["worker", "${DASK_SCHEDULER:-tcp://dask-scheduler:8786}", "--nthreads", "1",
              "--nworkers", "${DASK_WORKERS:-2}", "--no-dashboard"]
