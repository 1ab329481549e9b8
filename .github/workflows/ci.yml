# The same make targets as .ci/run, one job per stage so they run side by side here.
name: ci
on:
  push:
  pull_request:

jobs:
  lint:
    name: make lint (ruff, shellcheck, hadolint, actionlint)
    runs-on: ubuntu-24.04
    timeout-minutes: 20
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: '3.11'
      - uses: actions/setup-go@v5
        with:
          go-version: '1.23'
      - run: make lint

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
          sudo apt-get install -y "linux-modules-extra-$(uname -r)" iproute2
          sudo modprobe vcan
          sudo ip link add dev vcan0 type vcan
          sudo ip link set up vcan0
          ip -details link show vcan0
      - name: make test
        # Root is needed for the private network namespaces of the multi-process tests.
        run: sudo -E env "PATH=$PATH" ECO_REQUIRE_VCAN=1 make test

  containers:
    name: make image container-demo (BASE=${{ matrix.base }})
    runs-on: ubuntu-24.04
    timeout-minutes: 45
    strategy:
      fail-fast: false
      matrix:
        # local: the Debian base built by tools/build-base-image (what .ci/run builds);
        # ros:jazzy-ros-base: the Dockerfile's default, the system-ROS path, pulled here (fully
        # qualified: the bench's podman configuration searches no registry for short names)
        base: [local, 'docker.io/library/ros:jazzy-ros-base']
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: '3.11'
      - run: sudo apt-get update && sudo make setup-containers
      - name: make image
        run: sudo -E env "PATH=$PATH" ECO_IMAGE_BASE="${{ matrix.base }}" make image
      - name: make container-demo
        run: sudo -E env "PATH=$PATH" make container-demo
      - name: Keep the run directory
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: container-demo-${{ strategy.job-index }}
          path: runs/container-demo-*
          if-no-files-found: ignore

  vcan:
    name: make vcan-test (real SocketCAN in a QEMU guest)
    runs-on: ubuntu-24.04
    timeout-minutes: 30
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: '3.11'
      - uses: actions/cache@v4
        with:
          path: /var/cache/eco-bench/vcan-guest-*
          key: vcan-guest-${{ hashFiles('tools/build-vcan-guest', 'tools/vcan/guest-init', 'tools/vcan/guest-constraints.txt', 'requirements.txt') }}
      - run: sudo apt-get update && sudo -E env "PATH=$PATH" make setup-vcan
      - run: sudo -E env "PATH=$PATH" make vcan-test
