# Two commands on a fresh machine: `make demo` runs the main job, `make test` runs the tests.
# Each creates and fills the virtual environment .venv on first use.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
PIP := $(BIN)/python -m pip --disable-pip-version-check
# Every package is pinned, with its hashes, in lock/ (scripts/lock.py; `make lock` rewrites it):
# one lock per environment and Python. The project itself goes in editable, without deps.
PYVER := $(shell $(PYTHON) -c 'import sys; print("%d.%d" % sys.version_info[:2])')
DEV_LOCK := lock/dev-py$(PYVER).txt
DEMO_LOCK := lock/demo-py$(PYVER).txt
TEST_STAMP := $(VENV)/.installed-dev
DEMO_STAMP := $(VENV)/.installed-demo
LATEST := .venv-latest

.PHONY: demo test lint typecheck pytest bench clean venv lock lock-upgrade test-latest \
	robot-test robot-wheels robot-arm

venv: $(TEST_STAMP)

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

# `make test`'s environment: every extra (train, sim, ros, dev).
$(TEST_STAMP): $(DEV_LOCK) pyproject.toml | $(BIN)/python
	$(PIP) install --quiet --require-hashes -r $(DEV_LOCK)
	$(PIP) install --quiet --no-deps --no-build-isolation -e .
	touch $@

# `make demo`'s: the sim extra (with train), the same pins as the dev lock.
$(DEMO_STAMP): $(DEMO_LOCK) pyproject.toml | $(BIN)/python
	$(PIP) install --quiet --require-hashes -r $(DEMO_LOCK)
	$(PIP) install --quiet --no-deps --no-build-isolation -e .
	touch $@

demo: $(DEMO_STAMP)
	$(BIN)/python -m sim.demo --out demo_out

lint: $(TEST_STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

typecheck: $(TEST_STAMP)
	$(BIN)/mypy

pytest: $(TEST_STAMP)
	$(BIN)/python -m pytest -q

test: lint typecheck pytest

# Rewrite lock/ from pyproject.toml (keeping the pins that still fit); lock-upgrade takes the
# newest releases the ranges allow. tests/test_lock.py fails while a lock is stale.
lock: $(TEST_STAMP)
	$(BIN)/python scripts/lock.py

lock-upgrade: $(TEST_STAMP)
	$(BIN)/python scripts/lock.py --upgrade

# What `pip install aisra[...]` gets today: a throwaway venv with the newest releases that
# pyproject.toml allows (constraints.txt still picks the CPU torch), then lint, types, pytest.
# Not part of CI: it changes with the day's releases.
test-latest:
	rm -rf $(LATEST)
	$(PYTHON) -m venv $(LATEST)
	$(LATEST)/bin/python -m pip install --quiet --upgrade pip
	$(LATEST)/bin/python -m pip install --quiet -c constraints.txt -e ".[train,sim,ros,dev]"
	$(LATEST)/bin/python -m pip list --format=freeze > $(LATEST)/versions.txt
	touch $(LATEST)/.installed-dev
	$(MAKE) VENV=$(LATEST) TEST_STAMP=$(LATEST)/.installed-dev lint typecheck pytest

# The robot's install in venvs holding only numpy, onnxruntime and ROS from pip (made under
# .venv-robot/ by scripts/robot_env.py): colcon build, the installed node driven over DDS, and
# the node's own tests. `make test` runs the same through tests/robot/test_robot_envs.py.
# A case is DISTRO-PYTHON[-EXECUTOR]: `-events` runs the node on rclpy's events executor.
ROBOT_ENVS ?= jazzy-3.10 kilted-3.12 kilted-3.12-events
robot-test:
	set -e; for e in $(ROBOT_ENVS); do \
	  set -- $$(echo $$e | tr - ' '); \
	  AISRA_NODE_EXECUTOR=$${3:-single} $(PYTHON) scripts/robot_env.py test --distro $$1 --python $$2 -q; \
	done

robot-wheels:  # every robot-side pip dependency has aarch64 wheels (see docs/reference/node.md)
	$(PYTHON) scripts/robot_env.py wheels

# The robot core on an emulated arm64 Debian (debootstrap + qemu-user-static, aarch64 wheels):
# the core's tests, and the same class and probabilities as on x86 (scripts/robot_arm.py).
robot-arm: $(TEST_STAMP)
	$(BIN)/python scripts/robot_arm.py

bench: $(TEST_STAMP)  # each prints its figures; see README for the full-size runs
	$(BIN)/python benchmarks/bench_extract.py
	$(BIN)/python benchmarks/bench_train.py --grid-epoch-scale 0.05
	$(BIN)/aisra-bench -o bench_out --ros
	$(BIN)/python benchmarks/bench_suite.py

clean:
	rm -rf $(VENV) $(LATEST) .venv-robot demo_out .pytest_cache .mypy_cache .ruff_cache
