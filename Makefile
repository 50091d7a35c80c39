# The two commands a fresh clone needs (README.md, "Quick start"):
#   make run    set up .venv, then run the rig node with its default config;
#               ARGS='...' is appended inside --ros-args, e.g. ARGS='-p real_time_factor:=2.0',
#               and ARGS='-- --flag' passes a non-ROS argument to the node.
#   make test   set up .venv, then run the whole test suite (PYTEST_ARGS='...' adds pytest options).
# Setup is idempotent: it reinstalls only when requirements.txt or setup.py change (or .venv
# is gone), so a second `make run` / `make test` starts at once.

SHELL := /bin/bash
PYTHON ?= python3
VENV ?= .venv
ARGS ?=
PYTEST_ARGS ?=
# pytest-xdist workers: most node tests wait on DDS, so two share the two cores well.
TEST_WORKERS ?= 2

VENV_DIR := $(abspath $(VENV))
PY := $(VENV_DIR)/bin/python
PIP := $(PY) -m pip --disable-pip-version-check
SETUP_KEY := $(shell cat requirements.txt setup.py | sha256sum | cut -c1-16)
STAMP := $(VENV_DIR)/.stickslip_ros-setup-$(SETUP_KEY)
# The ROS 2 wheels install their ament index into the venv prefix; keep a sourced ROS 2
# workspace's AMENT_PREFIX_PATH if there is one.
RUN_ENV := OPENBLAS_NUM_THREADS=1 AMENT_PREFIX_PATH="$${AMENT_PREFIX_PATH:-$(VENV_DIR)}"

.PHONY: run test setup

run: setup
	$(RUN_ENV) $(VENV_DIR)/bin/rig --ros-args --params-file config/rig.yaml $(ARGS)

test: setup
	$(RUN_ENV) $(PY) -m pytest test -q -n $(TEST_WORKERS) $(PYTEST_ARGS)

setup: $(STAMP)

$(STAMP):
	@if [ ! -x $(PY) ]; then \
	  $(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info[:2] == (3, 11) else \
	    "the pinned ROS 2 Jazzy wheels need Python 3.11: make PYTHON=python3.11 ...")' && \
	  echo "creating $(VENV_DIR)" && $(PYTHON) -m venv $(VENV_DIR); \
	fi
	$(PIP) install -r requirements.txt
	@# Editable, and through PEP 660 so the console scripts land in .venv/bin (a legacy
	@# `setup.py develop` would follow setup.cfg's script_dir, meant for colcon).
	$(PIP) install --no-deps --no-build-isolation --use-pep517 -e .
	@# Make the venv an ament prefix for this package too (as colcon --symlink-install would):
	@# the index marker, package.xml and config/ linked to this source tree.
	mkdir -p $(VENV_DIR)/share/ament_index/resource_index/packages $(VENV_DIR)/share/stickslip_ros
	touch $(VENV_DIR)/share/ament_index/resource_index/packages/stickslip_ros
	ln -sfn $(CURDIR)/package.xml $(VENV_DIR)/share/stickslip_ros/package.xml
	ln -sfn $(CURDIR)/config $(VENV_DIR)/share/stickslip_ros/config
	@# The core's compiled kernel into numba's disk cache now, not at the rig's first start.
	$(RUN_ENV) $(PY) -c 'from stickslip_ros.core import warm_up; s = warm_up(); \
	  print("compiled kernel ready" if s is not None else "no numba: the numpy core serves")'
	rm -f $(VENV_DIR)/.stickslip_ros-setup-*
	touch $@
