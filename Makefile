# Set-up is incremental: the venv is rebuilt when requirements.txt changes, the colcon
# overlay when a package's manifest, setup files or installed data change. Python sources are
# symlinked, so editing them needs no rebuild.
SHELL := /bin/bash
PYTHON ?= python3
# The container keeps its venv outside the mounted workspace (ECO_VENV=/opt/eco-venv).
VENV ?= $(or $(ECO_VENV),.venv)
# Where a system ROS 2 Jazzy exists (the ros:jazzy image), use it instead of the PyPI wheels.
SYSTEM_ROS ?= $(if $(wildcard /opt/ros/jazzy/setup.bash),1,0)
ENV := source tools/eco_env.sh
PKG_INPUTS := $(shell find src -name package.xml -o -name setup.py -o -name setup.cfg \
	-o -path '*/resource/*' -o -path '*/config/*' -o -path '*/launch/*' -o -path '*/dbc/*' \
	-o -path '*/entry_points.txt' | grep -v __pycache__)
PYTEST_ARGS ?=
CARD ?= src/eco_bringup/config/cards/default.yaml

.PHONY: setup setup-ray setup-sumo setup-etsi-asn1 venv build test lint params demo campaigns bench clean ros2-tools

setup: $(VENV)/.stamp install/.stamp

venv: $(VENV)/.stamp

# Optional: the Ray backend of eco-sweep / eco-campaign --lockstep (requirements-ray.txt).
setup-ray: setup $(VENV)/.ray-stamp

$(VENV)/.ray-stamp: requirements-ray.txt
	$(VENV)/bin/pip install --quiet -r requirements-ray.txt
	@touch $@

# Optional: SUMO's actuated intersection (scenario.signal.source: sumo), about 800 MB.
setup-sumo: setup $(VENV)/.sumo-stamp

$(VENV)/.sumo-stamp: requirements-sumo.txt
	$(VENV)/bin/pip install --quiet -r requirements-sumo.txt
	@touch $@

# The ETSI ASN.1 source of SPATEM (from the c-its-parser crate), for v2x_bridge's independent
# decoder check; fetched at set-up because the tests run without internet.
setup-etsi-asn1: $(VENV)/.etsi-asn1-stamp

$(VENV)/.etsi-asn1-stamp: tools/fetch-etsi-asn1 $(VENV)/.stamp
	tools/fetch-etsi-asn1 $(VENV)/share/etsi-asn1
	@touch $@

$(VENV)/.stamp: requirements.txt
	@$(PYTHON) -c 'import sys; assert sys.version_info >= (3, 11), "python3 >= 3.11 is needed"'
ifeq ($(SYSTEM_ROS),1)
	@test -x $(VENV)/bin/python || $(PYTHON) -m venv --system-site-packages $(VENV)
	grep -v '^ros-jazzy-' requirements.txt > $(VENV)/requirements.system-ros.txt
	$(VENV)/bin/pip install --quiet -r $(VENV)/requirements.system-ros.txt
else
	@test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --upgrade pip==24.3.1
	$(VENV)/bin/pip install --quiet -r requirements.txt
endif
	@touch $@

install/.stamp: $(VENV)/.stamp $(PKG_INPUTS)
	$(if $(filter 1,$(SYSTEM_ROS)),source /opt/ros/jazzy/setup.bash &&) source $(VENV)/bin/activate && colcon --log-base log build --symlink-install \
		--event-handlers console_cohesion- summary- --base-paths src
	@touch $@

build: $(VENV)/.stamp
	$(if $(filter 1,$(SYSTEM_ROS)),source /opt/ros/jazzy/setup.bash &&) source $(VENV)/bin/activate && colcon --log-base log build --symlink-install --base-paths src \
		$(if $(PKG),--packages-select $(PKG))
	@touch install/.stamp

# Upstream Jazzy launch/launch_ros/launch_testing/ros2cli (vendored sources, see
# ../shared/vendor/ros2-jazzy-python/REVISIONS) for machines without a system ROS; the
# launch tests use them (or /opt/ros/jazzy's own tools, which then come first).
ROS2_TOOLS ?= .ros2-tools
ROS2_VENDOR ?= ../shared/vendor/ros2-jazzy-python
ros2-tools: $(VENV)/.stamp
ifeq ($(SYSTEM_ROS),1)
	@echo "system ROS 2 in /opt/ros/jazzy: its ros2 launch is used, nothing to install"
else
	@if [ -f $(ROS2_VENDOR)/install.sh ]; then \
	  bash $(ROS2_VENDOR)/install.sh $(ROS2_TOOLS) $(abspath $(VENV))/bin/python; \
	else echo "no $(ROS2_VENDOR)/install.sh: the launch tests will be skipped"; fi
endif

# The whole suite runs inside a private, loopback-only network namespace. It installs the
# optional Ray and SUMO groups too, so their tests run (and fail, not skip, without them).
test: setup ros2-tools setup-ray setup-sumo setup-etsi-asn1
	$(ENV) && ECO_REQUIRE_RAY=1 ECO_REQUIRE_SUMO=1 ECO_REQUIRE_V2X_ASN1=1 tools/netns-run python -m pytest $(PYTEST_ARGS)

# Python (ruff), every shell script (shellcheck, found by its #! line), the Dockerfile
# (hadolint) and the GitHub workflow (actionlint, which runs shellcheck on its steps).
lint: setup setup-lint
	$(ENV) && ruff check src tests tools
	$(ENV) && tools/lint-infra

# Regenerate every node's config/*.yaml from its ParamSpecs (the check runs in make test).
params: setup
	$(ENV) && eco-params --write

demo: setup
	$(ENV) && tools/netns-run eco-run $(CARD)

campaigns: setup setup-sumo
	$(ENV) && tools/netns-run eco-campaign paper-resilience && tools/netns-run eco-campaign paper-robustness \
		&& tools/netns-run eco-campaign sumo-actuated

bench: setup
	$(ENV) && tools/netns-run eco-bench all

clean:
	rm -rf build install log

# --- Containers, and the linters of the container and CI files (issue 25) ---
# make image: the bench image (docker/Dockerfile) with podman or docker, whichever exists; here
# on a Debian base built locally (tools/build-base-image), since no registry is reachable.
# make container-demo: one card with the node set split across five containers
# (docker/compose.yaml); the run directory lands in runs/, and the host checks it.
# The base rootfs and podman's storage are cached in ECO_CACHE_DIR (docs/CONTAINERS.md).
.PHONY: setup-containers image container-demo setup-lint
CONTAINER_APT_PACKAGES := podman runc debootstrap docker-compose debian-archive-keyring
CONTAINER_CARD ?= src/eco_bringup/config/cards/default.yaml
NO_ENGINE := $(if $(shell command -v podman || command -v docker),,1)

setup-containers:
	@tools/apt-install $(CONTAINER_APT_PACKAGES)

image:
	$(if $(NO_ENGINE),$(error make image: neither podman nor docker is installed; run 'make setup-containers'))
	@tools/container-image

container-demo: setup
	$(if $(NO_ENGINE),$(error make container-demo: neither podman nor docker is installed; run 'make setup-containers'))
	@tools/container-demo $(CONTAINER_CARD)

ACTIONLINT_VERSION := v1.7.12
setup-lint: $(VENV)/.lint-stamp

$(VENV)/.lint-stamp: requirements-lint.txt $(VENV)/.stamp
	$(VENV)/bin/pip install --quiet -r requirements-lint.txt
	@command -v go >/dev/null || { echo "make setup-lint: go is needed to build actionlint (https://go.dev/dl)" >&2; exit 3; }
	GOBIN=$(abspath $(VENV))/bin go install github.com/rhysd/actionlint/cmd/actionlint@$(ACTIONLINT_VERSION)
	@touch $@

# --- SocketCAN in a QEMU guest (issue 25) ---
# make vcan-test: the ROS-free DBW path over a real SocketCAN vcan0 in a cached QEMU guest
# (docs/VCAN.md). The guest (Debian kernel, busybox initrd, bookworm rootfs) is cached in
# VCAN_CACHE_DIR, keyed by its build script and pins; make setup-vcan installs the tools.
.PHONY: setup-vcan vcan-test
VCAN_CACHE_DIR ?= $(shell bash -c '. tools/eco_cache.sh && eco_cache_dir')
VCAN_APT_PACKAGES := qemu-system-x86 busybox-static cpio debootstrap kmod e2fsprogs
VCAN_QEMU ?= qemu-system-x86_64

setup-vcan: $(VENV)/.stamp
	@tools/apt-install $(VCAN_APT_PACKAGES)
	ECO_CACHE_DIR=$(VCAN_CACHE_DIR) tools/build-vcan-guest $(VCAN_CACHE_DIR)

# a missing qemu stops here, in one line (the script says the same when run directly)
vcan-test:
	$(if $(shell command -v $(VCAN_QEMU)),,$(error make vcan-test: $(VCAN_QEMU) is not installed; run 'make setup-vcan'))
	@ECO_CACHE_DIR=$(VCAN_CACHE_DIR) ECO_VCAN_QEMU=$(VCAN_QEMU) tools/vcan-test $(if $(VCAN_ARGS),-- $(VCAN_ARGS))
