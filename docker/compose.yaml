# The bench in containers (docker compose v2, docker-compose 1.29, or either against
# `podman system service`). Build the image first: `make image`.
#
# One container, one run (the card is a path inside the image, or a mounted one):
#   docker compose -f docker/compose.yaml run --rm bench eco-run src/eco_bringup/config/cards/default.yaml
# The node set split across containers, one per part (what `make container-demo` runs):
#   ECO_RUN_NAME=demo1 docker compose -f docker/compose.yaml up -d dbw spat planner tracker
#   ECO_RUN_NAME=demo1 docker compose -f docker/compose.yaml run --rm lead
# The lead is eco-run itself (recorder, monitor, verdict, eco-eval); each other service is
# an eco-run-part agent that runs its part's processes from the lead's plan in the shared
# run directory (eco_bringup/parts.py). The run directory lands on the host in
# ${ECO_HOST_RUNS:-../runs}/<ECO_RUN_NAME>.
#
# Every container shares the host's network and IPC namespaces: DDS between containers uses
# Fast DDS shared memory, which needs one IPC namespace (with podman's default private IPC
# 0 of 5 messages arrived), and CAN over udp_multicast needs one network. On the host that
# namespace is tools/netns-run's private loopback-only one when the engine's service runs
# inside it (make container-demo does that for podman); ECO_NETNS=1 is passed only then, so
# eco-run refuses CAN over UDP multicast on a real network and asks for vcan0.
x-bench: &bench
  image: ${ECO_IMAGE:-eco-bench:jazzy}
  network_mode: host
  ipc: host
  environment: &bench-env
    ROS_DOMAIN_ID: ${ROS_DOMAIN_ID:-0}
    ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST
    ECO_NETNS: ${ECO_NETNS:-0}
    ECO_CAN_INTERFACE: ${ECO_CAN_INTERFACE:-}
    ECO_CAN_CHANNEL: ${ECO_CAN_CHANNEL:-}
    ECO_RUNS_DIR: /runs
  volumes:
    - ${ECO_HOST_RUNS:-../runs}:/runs

x-part: &part
  <<: *bench
  stop_grace_period: 30s   # the agent stops its processes in order, each with its grace

services:
  bench:
    <<: *bench
    build:
      context: ..
      dockerfile: docker/Dockerfile
  lead:
    <<: *bench
    command: ["eco-run", "${CARD:-src/eco_bringup/config/cards/default.yaml}",
              "--run-dir", "/runs/${ECO_RUN_NAME:-compose-run}",
              "--remote-parts", "all"]
  dbw:
    <<: *part
    command: ["eco-run-part", "dbw", "--run-dir", "/runs/${ECO_RUN_NAME:-compose-run}"]
  spat:
    <<: *part
    command: ["eco-run-part", "spat", "--run-dir", "/runs/${ECO_RUN_NAME:-compose-run}"]
  planner:
    <<: *part
    command: ["eco-run-part", "planner", "--run-dir", "/runs/${ECO_RUN_NAME:-compose-run}"]
  tracker:
    <<: *part
    command: ["eco-run-part", "tracker", "--run-dir", "/runs/${ECO_RUN_NAME:-compose-run}"]
