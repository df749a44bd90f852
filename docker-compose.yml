# The two-node HIL in containers: the plant and the ECU talk only CAN frames
# from dbc/hev_powertrain.dbc, over python-can's udp_multicast on the compose
# network, so no host set-up is needed. Results land in ./runs.
#
#   docker compose up --build
#   HEVHIL_CASE=I HEVHIL_DURATION=20 docker compose up --abort-on-container-failure
#   docker compose --profile monitor up    # plus the live console; Ctrl-C ends it
#   docker compose --profile dashboard up  # plus the dashboard on http://127.0.0.1:8050/
#
# --abort-on-container-failure stops the other node when one fails. Avoid
# --abort-on-container-exit: the node that ends a few ms later would be stopped
# early (SIGTERM) and rightly exit non-zero.
#
# Linux host with vcan0: docker compose -f docker-compose.yml -f docker-compose.vcan.yml up

x-node-env: &node-env
  HEVHIL_CASE: ${HEVHIL_CASE:-III}
  HEVHIL_DURATION: ${HEVHIL_DURATION:-30}
  HEVHIL_CLOCK: ${HEVHIL_CLOCK:-realtime}
  # The bus, as python-can flags. An explicit IPv4 group (python-can's default
  # group is IPv6; compose networks are IPv4); the port isolates runs on one host.
  # hevhil's udp_multicast stays on loopback unless told otherwise: the containers
  # name their end of the compose bridge (eth0), so the frames cross the bridge
  # between them and go nowhere else (TTL 1: never routed off it).
  HEVHIL_BUS: >-
    --interface udp_multicast --channel 239.74.163.2
    --bus-kwargs port=${HEVHIL_PORT:-43113} interface=eth0

x-node: &node
  image: ${HEVHIL_IMAGE:-hevhil:latest}
  init: true                    # forward SIGTERM from `docker compose stop` to the node
  # Started as root only so docker/entrypoint.py can switch to the owner of
  # ./runs (the host user) before running the node; the node never runs as root.
  user: root
  cap_add: [SYS_NICE]           # kept by the entrypoint, so the real-time loop may raise its priority
  volumes:
    - ${HEVHIL_RUNS:-./runs}:/runs
  # The one place the node command line is written; each service names its node.
  # $$ defers expansion to the container's shell; $$HEVHIL_BUS splits into flags.
  command:
    - sh
    - -c
    - >-
      exec "$$HEVHIL_NODE" $$HEVHIL_BUS
      --clock "$$HEVHIL_CLOCK" --case "$$HEVHIL_CASE" --duration "$$HEVHIL_DURATION"
      --log "/runs/$$HEVHIL_NODE.log" --summary "/runs/$$HEVHIL_NODE.json"

services:
  plant:
    <<: *node
    build:
      context: .
      args:
        BASE_IMAGE: ${HEVHIL_BASE_IMAGE:-python:3.12-slim}
        WHEELS: ${HEVHIL_WHEELS:-}
    environment:
      <<: *node-env
      HEVHIL_NODE: plant_node

  ecu:
    <<: *node
    pull_policy: never          # the image the plant service builds
    depends_on: [plant]
    environment:
      <<: *node-env
      HEVHIL_NODE: ecu_node

  monitor:
    <<: *node
    profiles: [monitor]
    pull_policy: never
    tty: true                   # the console redraws in place
    environment:
      <<: *node-env
    command: ["sh", "-c", "exec hevhil monitor $$HEVHIL_BUS"]

  dashboard:
    <<: *node
    profiles: [dashboard]
    pull_policy: never
    environment:
      <<: *node-env
    # Published on the host's loopback only. Inside the container it must listen on
    # 0.0.0.0 (the published port arrives on the container's eth0), which the
    # dashboard says in a one-line warning; nothing but the host's 127.0.0.1 reaches it.
    ports: ["127.0.0.1:${HEVHIL_DASHBOARD_PORT:-8050}:8050"]
    command: ["sh", "-c", "exec hevhil dashboard $$HEVHIL_BUS --host 0.0.0.0 --port 8050"]
