# adverse_ros developer entry points. Needs GNU make, python3.11 on PATH, cmake (>= 3.22) and
# a C/C++ compiler (the adverse_msgs rosidl build), and pip access: install puts the pip
# packages pinned in pyproject.toml into .venv. Only `make test` also needs apt-get: where
# /usr/bin/chromium is missing it apt-gets Debian's chromium (with sudo unless root), which
# the report-render test uses; `make run` and the other targets never need a browser. `make
# test` also needs Node.js (>= 20) and npm, with registry access once: `make npm` npm-cis
# tests/js for the Foxglove client tests, offline after that.
#
#   make install   .venv + root project (editable, dev+build extras) + adverse_msgs
#   make chromium  Debian's chromium, for the report-render test (test depends on it)
#   make npm       tests/js's pinned npm packages (Foxglove's client and MCAP libraries, for
#                  tests/graph/test_foxglove_npm.py; npm ci, needs Node.js >= 20 and npm;
#                  test depends on it)
#   make test      chromium and npm, then pytest
#   make run       one closed-loop run of the graph (RUN_ARGS)
#   make train     train the driver networks
#   make train-corners  the corner-trained CIL and PilotNet (town_a + town01 demonstrations)
#   make train-carla  the CIL the paper's way: town_a + CARLA's Town01 demonstrations, from cil
#   make train-rl  train the RL driver (demos, cloning, PPO; <= 60 min, resumable: RL_ARGS)
#   make train-rl-reward  the RL driver from reward alone (A2C; resumable: RL_REWARD_ARGS)
#   make bench     every bench/*.py in turn
#   make clean     build dirs (keeps .venv)

SHELL := bash
.SHELLFLAGS := -euo pipefail -c
.DEFAULT_GOAL := install
.DELETE_ON_ERROR:

PYTHON_BOOT ?= python3.11
VENV        := .venv
PY          := $(VENV)/bin/python
# pip never prompts; torch etc. that are installed are never re-fetched (no --upgrade).
PIP         := $(PY) -m pip --no-input --disable-pip-version-check
export PIP_NO_INPUT := 1

# Both cores: one pytest worker each (every graph claims its own ROS domain), a test file to
# a worker so module fixtures (a world, a trained network) are built once.
PYTEST    ?= $(PY) -m pytest -q -n 2 --dist loadfile tests
RUN_ARGS  ?= attack --scenario intersection_right --region junction_turn --town town_a --driver cil --pattern-family two_lines --objective abs_steer_diff --optimizer bo --budget 30 --warmup 8 --out runs/default-campaign
TRAIN     ?= $(PY) -m adverse_ros.learning.train_all
RL_ARGS   ?= --minutes 60
RL_REWARD_ARGS ?= --run training/rl_a2c --minutes 60

STAMP_VENV     := $(VENV)/.stamp-venv
STAMP_DEPS     := $(VENV)/.stamp-deps
STAMP_MSGS     := $(VENV)/.stamp-msgs
STAMP_TF2      := $(VENV)/.stamp-tf2-msgs
STAMP_CHROMIUM := $(VENV)/.stamp-chromium
# Inside node_modules, so that removing node_modules installs again.
NPM_DIR        := tests/js
STAMP_NPM      := $(NPM_DIR)/node_modules/.stamp-npm
SUDO           := $(if $(filter 0,$(shell id -u)),,sudo)

# Inputs of the adverse_msgs build (its persistent build dir excluded).
MSGS_SRCS := $(shell find msgs_py -path msgs_py/build -prune -o -type f -print 2>/dev/null)

.PHONY: install chromium npm test run train train-corners train-carla train-rl train-rl-reward bench clean

install: $(STAMP_MSGS) $(STAMP_TF2)

chromium: $(STAMP_CHROMIUM)

# Headless Chromium renders the campaign report in a test, so only `make test` needs it.
# Debian's package, installed once (apt-get runs only where /usr/bin/chromium is missing).
$(STAMP_CHROMIUM): $(STAMP_VENV)
	@test -x /usr/bin/chromium || { $(SUDO) apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq --no-install-recommends chromium; }
	@touch $@

npm: $(STAMP_NPM)

# Foxglove's own npm libraries drive tests/graph/test_foxglove_npm.py (a live client, a bag
# reader): npm ci installs exactly package-lock.json's versions, again only when the package
# files change.
$(STAMP_NPM): $(NPM_DIR)/package.json $(NPM_DIR)/package-lock.json
	npm ci --prefix $(NPM_DIR) --no-audit --no-fund
	@touch $@

$(STAMP_VENV):
	@test -x $(PY) || $(PYTHON_BOOT) -m venv $(VENV)
	@# The root project is built without isolation; Python 3.11's bundled setuptools is too old.
	$(PIP) install -q "setuptools>=70.1"
	@touch $@

$(STAMP_DEPS): pyproject.toml $(STAMP_VENV)
	$(PIP) install --no-build-isolation -e '.[dev,build]'
	@touch $@

$(STAMP_MSGS): $(MSGS_SRCS) $(STAMP_DEPS)
	$(PIP) install --no-build-isolation ./msgs_py
	@touch $@

# tf2_msgs/TFMessage (/tf, /tf_static): no ROS 2 Jazzy wheel ships it, so it is built like
# adverse_msgs, with the same environment shim (msgs_py/cmake).
$(STAMP_TF2): $(shell find msgs_tf2 -type f 2>/dev/null) msgs_py/cmake/ros_wheels_env.cmake $(STAMP_DEPS)
	$(PIP) install --no-build-isolation ./msgs_tf2
	@touch $@

test: install $(STAMP_CHROMIUM) $(STAMP_NPM)
	$(PYTEST)

run: install
	$(PY) run_graph.py $(RUN_ARGS)

train: install
	$(TRAIN)

# The corner-trained drivers (--driver cil_corners; PilotNet beside it): town_a and town01.
train-corners: install
	$(TRAIN) --towns town_a,town01 --data data/demos_corners --suffix _corners

# CARLA's Town01 from its OpenDRIVE file with town_a (town02 held out), Codevilla noise; the
# CIL continues from weights/cil.pt for 35 min on 2 threads.
train-carla: install
	$(PY) -m adverse_ros.learning.demonstrations --out data/demos_carla --towns town_a,carla_town01
	$(PY) -m adverse_ros.learning.training --model cil --shards data/demos_carla \
	  --out weights/cil_carla.pt --epochs 40 --max-minutes 35 --threads 2 --init weights/cil.pt \
	  --out-dir docs/training/carla

train-rl: install
	nice -n 10 $(PY) -m adverse_ros.learning.rl $(RL_ARGS)

# CARLA's RL baseline from reward alone (A2C, 9 actions, gray 84x84) in CARLA's Town01 and
# town_a, 10 env processes: one 3M-step budget over resumes. It continues the project's run
# in training/rl_a2c (checkpoint, logs, the best and newest snapshots: committed, so the
# budget spans machines); 60 min a run (RL_REWARD_ARGS="--run training/rl_a2c --minutes 180").
train-rl-reward: install
	nice -n 10 $(PY) -m adverse_ros.learning.rl.a2c $(RL_REWARD_ARGS)

bench: install
	@shopt -s nullglob; for f in bench/*.py; do echo "== $$f"; $(PY) "$$f"; done

clean:
	rm -rf msgs_py/build build dist .pytest_cache adverse_ros.egg-info
