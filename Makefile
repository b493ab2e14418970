# Every target depends on the virtual environment, so each works as the first command on a
# fresh clone.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
DATASET ?= data/city.yaml
OUT ?=
ARGS ?=

.PHONY: setup report test lint bench clean

setup: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $@

report: setup
	$(BIN)/python -m solver run $(DATASET) $(if $(OUT),--out $(OUT)) $(ARGS)

lint: setup
	$(BIN)/ruff check solver tests benchmarks

test: lint
	$(BIN)/python -m pytest

bench: setup
	$(BIN)/python benchmarks/bench_paths.py
	$(BIN)/python benchmarks/bench_schedule.py
	$(BIN)/python benchmarks/bench_trajectory.py
	$(BIN)/python benchmarks/bench_fidelity.py

clean:
	rm -rf outputs/*/ .pytest_cache .ruff_cache
