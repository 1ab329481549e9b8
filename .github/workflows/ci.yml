name: ci
on:
  push:
  pull_request:

jobs:
  test:
    name: make test (SocketCAN vcan0 required)
    runs-on: ubuntu-24.04
    timeout-minutes: 60
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: '3.11'
      - name: Create vcan0
        run: |
          sudo apt-get update
          sudo apt-get install -y linux-modules-extra-$(uname -r) iproute2
          sudo modprobe vcan
          sudo ip link add dev vcan0 type vcan
          sudo ip link set up vcan0
          ip -details link show vcan0
      - name: make test
        # Root is needed for the private network namespaces of the multi-process tests.
        run: sudo -E env "PATH=$PATH" ECO_REQUIRE_VCAN=1 make test

  docker:
    name: docker image (ros:jazzy-ros-base)
    runs-on: ubuntu-24.04
    timeout-minutes: 45
    steps:
      - uses: actions/checkout@v4
      - name: Build
        run: docker build -f docker/Dockerfile -t eco-bench:jazzy .
      - name: Smoke test inside the image
        run: |
          docker run --rm eco-bench:jazzy bash -c \
            'python -c "import rclpy, casadi, can, cantools, mcap; print(\"ok\")" && ros2 pkg list | grep -E "^(spat_sim|eco_planner_pkg|eco_bringup)$"'
      - name: Launch test inside the image, then rosbag2 reads the bag
        # The system's ros2 launch runs eco_test.launch.py on the default card in a private
        # network namespace (SYS_ADMIN); then the first real rosbag2 check of the recorder's
        # output: `ros2 bag info` and a short `ros2 bag play` of the bag the test wrote.
        run: |
          mkdir -p ci-out
          docker run --rm --cap-add SYS_ADMIN --cap-add NET_ADMIN \
            --security-opt seccomp=unconfined --security-opt apparmor=unconfined \
            -v "$PWD/ci-out:/out" eco-bench:jazzy bash -c '
              set -euo pipefail
              source tools/eco_env.sh
              python -m pytest -q -p no:cacheprovider --basetemp=/out/pytest \
                src/eco_bringup/test/test_launch.py -k ends_by_itself
              bag=$(dirname "$(ls /out/pytest/launch*/run/run.mcap | head -1)")
              ros2 bag info "$bag"
              timeout 120 ros2 bag play "$bag" --playback-duration 5
            '
      - name: Keep the launch test's run directory
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: launch-test-run
          path: ci-out/pytest
          if-no-files-found: ignore
