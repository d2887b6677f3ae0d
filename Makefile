# Entry points: `make demo` (small grid-world reproduction) and `make test`. Both set up .venv on first use.
SHELL := /bin/bash
.DEFAULT_GOAL := help

# PYTHONDONTWRITEBYTECODE=1 is set on this machine: without a cache folder every start recompiles torch (~10 s).
export PYTHONPYCACHEPREFIX := $(CURDIR)/.cache/pycache
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.synced
UV = $(shell command -v uv 2>/dev/null || echo python3 -m uv)
WORKERS ?= 2

.PHONY: help setup demo test lint format clean

help:
	@echo "make demo   - set up, then RCPO vs fixed penalties vs the exact optimum on the Mars rover -> results/demo/"
	@echo "make test   - set up, then lint and the test suite"
	@echo "make lint   - ruff check and format check;  make format - apply ruff format"

# (Re)create the venv when it is missing or older than the lock; install uv with pip if absent.
$(STAMP): pyproject.toml uv.lock
	@command -v uv >/dev/null 2>&1 || python3 -m uv --version >/dev/null 2>&1 || python3 -m pip install --quiet uv || python3 -m pip install --quiet --user uv
	$(UV) sync --frozen --extra ray
	@touch $@

setup: $(STAMP)

demo: $(STAMP)
	$(PY) -m benchmark.demo --out results/demo --workers $(WORKERS)

test: $(STAMP) lint
	$(PY) -m pytest -q

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

format: $(STAMP)
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

clean:
	rm -rf .cache runs
