# Two commands on a fresh machine: `make demo` runs the main job, `make test` runs the tests.
# Each creates and fills the virtual environment .venv on first use.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
ROS_EXTRA ?= ,ros

.PHONY: demo test lint typecheck pytest bench clean venv robot-test robot-wheels

venv: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -c constraints.txt -e ".[dev$(ROS_EXTRA)]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/python -m sim.demo --out demo_out

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

typecheck: $(STAMP)
	$(BIN)/mypy

pytest: $(STAMP)
	$(BIN)/python -m pytest -q

test: lint typecheck pytest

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

robot-wheels:  # every robot-side pip dependency has aarch64 wheels (see docs/node.md)
	$(PYTHON) scripts/robot_env.py wheels

bench: $(STAMP)  # each prints its figures; see README for the full-size runs
	$(BIN)/python benchmarks/bench_extract.py
	$(BIN)/python benchmarks/bench_train.py --grid-epoch-scale 0.05
	$(BIN)/aisra-bench -o bench_out --ros
	$(BIN)/python benchmarks/bench_suite.py

clean:
	rm -rf $(VENV) .venv-robot demo_out .pytest_cache .mypy_cache .ruff_cache
