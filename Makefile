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

.PHONY: setup venv build test lint demo campaigns bench clean

setup: $(VENV)/.stamp install/.stamp

venv: $(VENV)/.stamp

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

# The whole suite runs inside a private, loopback-only network namespace.
test: setup
	$(ENV) && tools/netns-run python -m pytest $(PYTEST_ARGS)

lint: setup
	$(ENV) && ruff check src tests tools

demo: setup
	$(ENV) && tools/netns-run eco-run $(CARD)

campaigns: setup
	$(ENV) && tools/netns-run eco-campaign paper-resilience && tools/netns-run eco-campaign paper-robustness

bench: setup
	$(ENV) && tools/netns-run eco-bench all

clean:
	rm -rf build install log
