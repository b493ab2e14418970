# Every target depends on the virtual environment, so each works as the first command on a
# fresh clone.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
DATASET ?= data/city.yaml
OUT ?=
ARGS ?=
# `make report LANG=zh` gives the Chinese report. LANG is also the locale variable of the
# environment, so only the values en and zh count here.
REPORT_LANG := $(filter en zh,$(LANG))
TEX_PACKAGES := texlive-xetex texlive-latex-recommended texlive-latex-extra texlive-lang-chinese latexmk

.PHONY: setup system-deps report-deps report test test-fast lint bench bench-all clean

setup: $(VENV)/.installed

# Debian packages beyond PyPI: TeX (XeLaTeX, ctex, latexmk) for report.pdf, and a CJK font for
# the Chinese figures (without it they fall back to English labels, with a warning). Without
# TeX the report stage writes report.md and report.tex and says how to get the PDF.
# `make system-deps` installs them (root or password-less sudo, apt); `make report` does the
# same first when they are missing and it can (NO_SYSTEM_DEPS=1 skips the step), and otherwise
# says what to install. Nothing happens when everything is there.
SYSTEM_PACKAGES := fonts-noto-cjk $(TEX_PACKAGES)
HAVE_SYSTEM_DEPS = { fc-list 2>/dev/null | grep -qi "Noto Sans CJK" && command -v latexmk >/dev/null \
	&& command -v xelatex >/dev/null && kpsewhich ctexart.cls >/dev/null && kpsewhich adjustbox.sty >/dev/null; }
SUDO = $(if $(filter 0,$(shell id -u)),,sudo -n)

system-deps:
	@if $(HAVE_SYSTEM_DEPS); then :; \
	elif command -v apt-get >/dev/null 2>&1 && { [ "$$(id -u)" = 0 ] || sudo -n true 2>/dev/null; }; then \
		echo "installing $(SYSTEM_PACKAGES) from the Debian packages (TeX for report.pdf, a CJK font; about 1 GB: under a minute on a fast mirror, longer on a slow one)"; \
		$(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq --no-install-recommends \
			$(SYSTEM_PACKAGES) >/dev/null; \
	else echo "system-deps: cannot install here (needs apt and root or password-less sudo); for report.pdf install TeX with XeLaTeX, ctex, adjustbox and latexmk (Debian: $(SYSTEM_PACKAGES)) and a CJK font yourself"; fi

report-deps:
	@if [ "$(NO_SYSTEM_DEPS)" = 1 ] || $(HAVE_SYSTEM_DEPS); then :; else $(MAKE) --no-print-directory system-deps; fi

# The versions are those of constraints.txt, the ones the tests were run with (same input, same
# plan: docs/determinism.md).
# pip byte-compiles what it installs on one core (24 s of the install's 44 s); compileall does
# the same on every core. (The byte code must be there before the tests: where
# PYTHONDONTWRITEBYTECODE is set, Python would compile every module again at every import.)
# Beside it, a small run compiles the numba kernels a run uses (A*, the closed loop's filter
# and plant), which numba caches in the __pycache__ beside each: about 15 s that the first run,
# or every test worker, would spend otherwise. (The minimum-snap ablation's kernels compile at
# its first use: 10 s more here for every user.)
WARM = $(BIN)/python -m solver run data/sanity.yaml --out $(VENV)/warm --quiet --set safety.margin=0 \
	--set fidelity.runs=1 --set fidelity.workers=1
$(VENV)/.installed: pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet --no-compile -c constraints.txt -e '.[dev,cluster]'
	@echo "byte-compiling the environment and compiling the numba kernels on a small run (about 20 s, once)"
	$(BIN)/python -W ignore -m compileall -q -j 0 $(VENV)/lib & compiling=$$!; \
		$(WARM) --until fidelity; \
		warmed=$$?; wait $$compiling && [ $$warmed = 0 ]
	rm -rf $(VENV)/warm
	touch $@

report: setup report-deps
	LC_ALL=C.UTF-8 LANG=C.UTF-8 $(BIN)/python -m solver run $(DATASET) $(if $(OUT),--out $(OUT)) \
		$(if $(REPORT_LANG),--lang $(REPORT_LANG)) $(ARGS)

lint: setup
	$(BIN)/ruff check solver tests benchmarks
	$(BIN)/python -m pytest -p no:cacheprovider --durations-min=60 tests/test_layers.py

# The suite on every core, up to four workers; a module's tests stay on one worker, so that its
# module-scoped runs are made once (each worker makes the session's shared run once).
XDIST = -n auto --maxprocesses=4 --dist loadscope

test: lint
	$(BIN)/python -m pytest $(XDIST)

# The edit-test loop: lint and the tests not marked slow (unit tests and small scenarios;
# the modules that run the pipeline through several stages are marked in tests/conftest.py).
test-fast: lint
	$(BIN)/python -m pytest $(XDIST) -m "not slow"

# The scale benchmark: one table (about 25 minutes on 2 cores; QUICK=1 stops at 50 drones).
bench: setup
	$(BIN)/python benchmarks/bench_scale.py $(if $(QUICK),--quick)

# Every benchmark script, each with its own tables.
bench-all: bench
	$(BIN)/python benchmarks/bench_paths.py
	$(BIN)/python benchmarks/bench_schedule.py
	$(BIN)/python benchmarks/bench_trajectory.py
	$(BIN)/python benchmarks/bench_fidelity.py
	$(BIN)/python benchmarks/bench_figures.py
	$(BIN)/python benchmarks/bench_sweep.py

clean:
	rm -rf outputs/*/ .pytest_cache .ruff_cache
