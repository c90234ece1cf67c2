# One image for every Wingman service; `wingman compose --docker` writes the
# compose file that runs it (network_mode: host, one container per service).
#
#   docker build -f deploy/docker/Dockerfile -t wingman:latest .
FROM python:3.11-slim

# curl: the http healthchecks of the generated compose file.
RUN apt-get update \
    && apt-get install -y --no-install-recommends curl \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /app
# README.md* so that a checkout without one still builds.
COPY pyproject.toml README.md* ./
COPY services ./services
COPY shared ./shared
RUN pip install --no-cache-dir .

ENV PYTHONUNBUFFERED=1
# The fleet file is mounted here by the generated compose file.
ENV WINGMAN_FLEET=/etc/wingman/fleet.yaml
CMD ["wingman", "--help"]
