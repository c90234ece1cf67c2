# The Wingman process graph, for `wingman up` (see services/launcher/compose.py).
#
#   wingman up --sim          simulated fleet (profile sim), recording to ./runs
#                             (of the directory it runs in; --runs-dir DIR elsewhere)
#   wingman up --no-record    real fleet (profile real), no MCAP recording
#   wingman ps | logs SERVICE [-f] | down
#   wingman compose --docker -o deploy/docker/compose.yaml
#
# A healthcheck passes as soon as one check does; start_period is how long a
# slow start (a loaded host: the API took 8 s) may fail before it counts.
#
# Adding a drone is one entry in the fleet file: each per-drone service below
# runs once per drone id, with ${drone} replaced.
name: wingman

x-wingman:
  prefix: wingman
  fleet: ../config/fleet.yaml   # relative to this file
  api_url: http://127.0.0.1:8000
  restart: {max_restarts: 5, window: 60s, backoff: 0.5s, backoff_max: 8s, reset_after: 10s}

services:
  router:
    command: wingman router --config ${fleet} --prefix ${prefix}
    restart: on-failure
    healthcheck: {liveliness: "router/*", start_period: 30s}

  sim:
    profiles: [sim]
    command: wingman sim --config ${fleet} --prefix ${prefix} --live   # `wingman pointer` moves the pointer
    depends_on:
      router: {condition: service_healthy}
    restart: on-failure
    healthcheck: {liveliness: "sim/*", start_period: 30s}

  mocap:
    command: wingman mocap --config ${fleet} --prefix ${prefix}
    depends_on:
      router: {condition: service_healthy}
      sim: {condition: service_healthy}   # the simulated arena serves NatNet; dropped when off
    restart: on-failure
    healthcheck: {liveliness: "mocap/*", start_period: 30s}

  gateway-${drone}:
    x-wingman: {per_drone: true}
    command: wingman gateway --config ${fleet} --prefix ${prefix} --drone ${drone}
    depends_on:
      router: {condition: service_healthy}
      sim: {condition: service_healthy}   # dropped when the sim profile is off
    restart: on-failure
    healthcheck: {liveliness: "gateway/${drone}", start_period: 30s}

  controller-${drone}:
    x-wingman: {per_drone: true}
    command: wingman controller --config ${fleet} --prefix ${prefix} --drone ${drone}
    depends_on:
      gateway-${drone}: {condition: service_healthy}
    restart: on-failure
    healthcheck: {liveliness: "controller/${drone}", start_period: 30s}

  api:
    command: wingman api --config ${fleet} --prefix ${prefix}
    depends_on:
      router: {condition: service_healthy}
    restart: on-failure
    healthcheck: {http: "${api_url}/healthz", start_period: 30s}

  foxglove:                               # Foxglove live: ws://127.0.0.1:8765 (fleet file's foxglove)
    command: wingman foxglove --config ${fleet} --prefix ${prefix}
    depends_on:
      router: {condition: service_healthy}
    restart: on-failure
    healthcheck: {liveliness: "foxglove/*", start_period: 30s}

  record:
    profiles: [record]
    command: wingman record --config ${fleet} --prefix ${prefix} --runs-dir ${runs_dir}
    depends_on:
      router: {condition: service_healthy}
    restart: on-failure
    healthcheck: {liveliness: "record/*", start_period: 30s}   # its file is open
