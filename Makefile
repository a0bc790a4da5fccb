# biped_locomotion: `make demo` walks the robot, `make test` runs the tests.
# Both first run `make setup`, which is fast when nothing changed.
SHELL := /bin/bash

VENV   ?= $(CURDIR)/.venv
PYTHON ?= python3.11

# Environment for anything that uses ROS from the venv: the venv is the ROS prefix
# (AMENT_PREFIX_PATH), discovery stays on this host, Fast DDS uses UDP only (not /dev/shm).
ROS_ENV = VIRTUAL_ENV=$(VENV) PATH="$(VENV)/bin:$$PATH" AMENT_PREFIX_PATH=$(VENV) \
          ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST FASTDDS_BUILTIN_TRANSPORTS=UDPv4

.PHONY: setup test demo clean distclean

setup:
	@VENV="$(VENV)" PYTHON="$(PYTHON)" bash tools/setup.sh

test: setup
	$(ROS_ENV) $(VENV)/bin/python -m pytest -q test

demo: setup
	$(ROS_ENV) $(VENV)/bin/biped demo --json runs/demo.json

# Build tree only (biped_msgs' CMake build and the tests' CasADi cache build/casadi-cache);
# the venv (with biped_msgs installed in it) stays.
clean:
	rm -rf build

distclean: clean
	rm -rf $(VENV) *.egg-info
