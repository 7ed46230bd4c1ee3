# ikplay — the two commands of the README:
#   make run    set everything up (a private .venv) and open the playground
#   make test   set everything up and run the whole test suite (headless, EGL + Xvfb)
#   make robots add the robot gallery (example-robot-data, a 131 MB wheel; `make test` needs it)
# Each target warms the compiled solver kernels first (python -m ikcore.compiled --warm: ~15-20 s
# of CPU once, split over worker processes on 2+ cores (IKPLAY_COMPILE_JOBS=1: one process), into
# ~/.cache/ikplay/numba or $XDG_CACHE_HOME/ikplay/numba; ~1 s when warm).
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.ikplay-installed
ROBOTS_STAMP := $(VENV)/.ikplay-robots-installed
# the test runner (a variable so tests/test_install.py can check that `make test` stops before it)
PYTEST ?= $(BIN)/python -m pytest

.PHONY: run test setup robots lint bench clean

run: $(STAMP)
	@$(BIN)/python -m app.cli.doctor --window
	$(BIN)/ikplay

# the doctor first: without EGL or Xvfb it stops at once with the apt-get line (the window tests
# would otherwise fail minutes into the run)
# the gallery's tests need the robots extra, so the test setup installs it (~20 s here)
test: $(STAMP) $(ROBOTS_STAMP)
	@$(BIN)/python -m app.cli.doctor --gl --xvfb
	OPENBLAS_NUM_THREADS=$${OPENBLAS_NUM_THREADS:-1} $(PYTEST) -q

setup: $(STAMP)

robots: $(ROBOTS_STAMP)

lint: $(STAMP)
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

bench: $(STAMP)
	$(BIN)/ikplay bench all --quick

$(STAMP): pyproject.toml setup.py
	@command -v $(PYTHON) >/dev/null 2>&1 || { \
	  echo "ikplay needs Python 3.11+: install it (Debian/Ubuntu: sudo apt-get install python3 python3-venv)"; exit 1; }
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else 1)' || { \
	  echo "ikplay needs Python 3.11 or newer; $(PYTHON) is $$($(PYTHON) --version 2>&1). Set PYTHON=python3.11 (or newer)."; exit 1; }
	@$(PYTHON) -c 'import venv, ensurepip' 2>/dev/null || { \
	  echo "Python's venv module is missing: sudo apt-get install python3-venv"; exit 1; }
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	@# the compiled solver kernels: one cold compile now (~20 s), not in the first window / test run
	$(BIN)/python -m ikcore.compiled --warm
	@touch $(STAMP)

$(ROBOTS_STAMP): $(STAMP) pyproject.toml
	$(BIN)/python -m pip install --quiet -e '.[robots]'
	@touch $(ROBOTS_STAMP)

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .hypothesis
