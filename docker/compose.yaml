# Run one test card against the host's CAN (vcan0 or a real interface) with host networking.
#   docker compose -f docker/compose.yaml run --rm bench eco-run src/eco_bringup/config/cards/default.yaml
#   CARD=src/eco_bringup/config/cards/default.yaml docker compose -f docker/compose.yaml up run-card
# DDS stays on the host's loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST); CAN uses
# SocketCAN, so no UDP multicast leaves the host.
services:
  bench:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: eco-bench:jazzy
    network_mode: host
    ipc: host            # Fast DDS shared-memory transport between the container's nodes
    cap_add: [NET_ADMIN, SYS_ADMIN]   # SYS_ADMIN: tools/netns-run for the isolated test suite
    environment:
      ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST
      ECO_CAN_INTERFACE: ${ECO_CAN_INTERFACE:-socketcan}
      ECO_CAN_CHANNEL: ${ECO_CAN_CHANNEL:-vcan0}
      ECO_RUNS_DIR: /ros2_ws/runs
    volumes:
      - ..:/ros2_ws
    working_dir: /ros2_ws
  run-card:
    extends:
      service: bench
    command: ["eco-run", "${CARD:-src/eco_bringup/config/cards/default.yaml}"]
  test:
    extends:
      service: bench
    command: ["make", "test"]
