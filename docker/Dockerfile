# The bench image, on either base:
#   BASE=ros:jazzy-ros-base (default): Ubuntu 24.04 with the system ROS 2 Jazzy; `make setup`
#     finds /opt/ros/jazzy and installs only the non-ROS pins of requirements.txt into a
#     venv that sees the system packages; rosbag2's MCAP plugin comes from apt.
#   BASE=localhost/eco-base:bookworm (tools/build-base-image, no registry needed): Debian 12
#     with Python 3.11 and no /opt/ros; `make setup` installs ROS 2 Jazzy from the PyPI
#     wheels of requirements.txt.
# Build it with `make image` (podman or docker, whichever exists). The optional secret
# `host_ca` is a CA bundle for pip where a TLS proxy re-signs PyPI (tools/container-image
# passes the host's).
ARG BASE=ros:jazzy-ros-base
FROM ${BASE}

SHELL ["/bin/bash", "-o", "pipefail", "-c"]
ENV DEBIAN_FRONTEND=noninteractive \
    ECO_VENV=/opt/eco-venv \
    ECO_CONTAINER=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PYTHONUNBUFFERED=1 \
    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

COPY docker/apt-packages.txt /tmp/apt-packages.txt
# The package set follows the base: the system ROS one where /opt/ros/jazzy exists.
RUN if [ -f /opt/ros/jazzy/setup.bash ]; then base=ros; else base=debian; fi \
 && apt-get update \
 && sed -n "s/^$base //p" /tmp/apt-packages.txt \
    | xargs apt-get install -y --no-install-recommends \
 && rm -rf /var/lib/apt/lists/* /tmp/apt-packages.txt

COPY docker/entrypoint.sh /usr/local/bin/eco-entrypoint
WORKDIR /ros2_ws
# Dependencies first, so source and tool edits do not invalidate the venv layer: make venv
# needs only these two files.
COPY requirements.txt Makefile ./
RUN --mount=type=secret,id=host_ca \
    if [ -s /run/secrets/host_ca ]; then export PIP_CERT=/run/secrets/host_ca; fi \
 && make venv && rm -rf /root/.cache/pip

# The workspace in one layer (.dockerignore keeps the host's venv, overlay and runs out):
# with podman's vfs storage every layer is a full copy of the image.
COPY . .
RUN make setup && chmod +x /usr/local/bin/eco-entrypoint
ENTRYPOINT ["/usr/local/bin/eco-entrypoint"]
CMD ["bash"]
