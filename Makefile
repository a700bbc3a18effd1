# The two commands of the README's quick start: `make demo` and `make test`.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export MUJOCO_GL ?= egl

.PHONY: install demo test lint bench clean

$(STAMP): pyproject.toml setup.py constraints.txt peg_in_hole/control/_tickloop.c
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	# The CPU build of torch first: a bare `torch` requirement would pull a multi-GB CUDA build.
	$(BIN)/pip install --quiet torch==2.13.0
	# Every other package at the version the committed results were made with (constraints.txt).
	$(BIN)/pip install --quiet -c constraints.txt -e '.[dev,ray]'
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/peg-in-hole demo --out runs/demo

test: $(STAMP)
	$(BIN)/ruff check peg_in_hole tests benchmarks
	$(BIN)/mypy
	$(BIN)/pytest -q

lint: $(STAMP)
	$(BIN)/ruff check peg_in_hole tests benchmarks
	$(BIN)/ruff format --check peg_in_hole tests benchmarks
	$(BIN)/mypy

# The quick benchmark scripts; each prints its figures (see the README for what they mean).
bench: $(STAMP)
	$(BIN)/python benchmarks/rewards.py
	$(BIN)/python benchmarks/ik.py
	$(BIN)/python benchmarks/sim_throughput.py
	$(BIN)/python benchmarks/latency.py

clean:
	rm -rf $(VENV) runs .pytest_cache .mypy_cache .ruff_cache
