# One image for every service of docker-compose.yml: the frobot package with the FMUs built in.
FROM python:3.11-slim
RUN apt-get update && apt-get install -y --no-install-recommends cmake gcc libc6-dev \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /opt/frobot
COPY pyproject.toml README.md ./
COPY plant plant
COPY bridge bridge
COPY controllers controllers
COPY scenarios scenarios
ENV FROBOT_FMU_DIR=/opt/frobot/fmu
RUN pip install --no-cache-dir . && frobot plant build --out /opt/frobot/fmu
ENTRYPOINT ["frobot"]
