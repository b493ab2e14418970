# Every target depends on the virtual environment, so each works as the first command on a
# fresh clone.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
DATASET ?= data/city.yaml
OUT ?=
ARGS ?=

.PHONY: setup system-deps report test lint bench clean

setup: $(VENV)/.installed

# Debian packages the figures need beyond PyPI: a CJK font for `figures.lang=zh` (without one
# the Chinese figures fall back to English labels, with a warning). Needs root and apt.
system-deps:
	@if command -v apt-get >/dev/null 2>&1; then \
		fc-list | grep -qi "Noto Sans CJK" || { apt-get update -qq && \
		DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends fonts-noto-cjk; }; \
	else echo "system-deps: no apt-get here; install a CJK font (e.g. Noto Sans CJK) yourself"; fi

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
	$(BIN)/python benchmarks/bench_figures.py

clean:
	rm -rf outputs/*/ .pytest_cache .ruff_cache
