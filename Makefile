# Two commands on a fresh machine: `make demo` runs the main job, `make test` runs the tests.
# Each creates and fills the virtual environment .venv on first use.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
ROS_EXTRA ?= ,ros

.PHONY: demo test lint typecheck pytest bench clean venv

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

bench: $(STAMP)  # each prints its figures; see README for the full-size runs
	$(BIN)/python benchmarks/bench_extract.py
	$(BIN)/python benchmarks/bench_train.py --grid-epoch-scale 0.05
	$(BIN)/aisra-bench -o bench_out --ros

clean:
	rm -rf $(VENV) demo_out .pytest_cache .mypy_cache .ruff_cache
