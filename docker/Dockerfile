# The bench on a full ROS 2 Jazzy install (ros:jazzy-ros-base, Ubuntu 24.04, Python 3.12).
# Build from the workspace root:  docker build -f docker/Dockerfile -t eco-bench .
# The system ROS is used; `make setup` detects /opt/ros/jazzy and installs only the
# non-ROS pins of requirements.txt into a venv that sees the system packages.
FROM ros:jazzy-ros-base

SHELL ["/bin/bash", "-o", "pipefail", "-c"]
ENV DEBIAN_FRONTEND=noninteractive \
    ECO_VENV=/opt/eco-venv \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PYTHONUNBUFFERED=1 \
    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

RUN apt-get update \
 && apt-get install -y --no-install-recommends \
      python3-venv python3-pip make iproute2 util-linux can-utils kmod \
      ros-jazzy-rosbag2-storage-mcap \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /ros2_ws
# Dependencies first, so source edits do not invalidate the venv layer.
COPY requirements.txt Makefile ./
COPY tools/ tools/
RUN make venv

COPY conftest.py pytest.ini ruff.toml ./
COPY tests/ tests/
COPY src/ src/
RUN make setup

COPY docker/entrypoint.sh /usr/local/bin/eco-entrypoint
RUN chmod +x /usr/local/bin/eco-entrypoint
ENTRYPOINT ["/usr/local/bin/eco-entrypoint"]
CMD ["bash"]
