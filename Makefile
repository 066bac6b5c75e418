# hrc-bench: one command each for the main job and the tests, on a fresh machine.
#   make smoke   set up, build the demonstrations, train and evaluate the reference baselines at
#                the smoke budget, and print a summary of the leaderboard tables (about 11 minutes on 2 cores: see the README)
#   make test    set up and run the test suite (what CI runs)
#   make full    the same as smoke at the full budget, published to leaderboards/

PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
JOBS   ?= auto         # processes `make test` runs the tests in (one per core)
export MINARI_DATASETS_PATH ?= $(CURDIR)/runs/minari

.PHONY: setup smoke full test lint docs docs-figure clean

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	# the CPU build of torch first: a plain torch requirement would pull a multi-GB CUDA build
	$(BIN)/pip install --quiet torch==2.13.0
	$(BIN)/pip install --quiet -e ".[all]"
	touch $@

setup: $(BIN)/.installed

# The main job: baselines/run_all.py runs its jobs (dataset builds, each seed of each baseline and
# its merge, reference policies) on a local Ray instance it starts and stops, one per core at a
# time, each into runs/<budget>/logs/<job>.log; `--list` shows them, `--address` uses a cluster.
smoke: setup
	@start=$$(date +%s); \
	$(BIN)/python baselines/run_all.py --budget smoke && \
	$(BIN)/hrc-bench leaderboard build --submissions runs/smoke/submissions --out runs/smoke/leaderboard --summary && \
	echo "make smoke: jobs and tables in $$(( $$(date +%s) - start )) s (set-up not counted)"

full: setup
	$(BIN)/python baselines/run_all.py --budget full --publish
	$(BIN)/hrc-bench leaderboard build --print

# The tests spread over the cores (pytest-xdist; worksteal: an idle process takes tests queued
# for a busy one, so the long tests do not pile up at the end); the benchmarks then run alone, as they
# time the machine. `JOBS=0 make test` runs the tests in this one process.
# The leaderboard page's browser tests need headless Chromium: .ci/browser installs it (Debian's
# package, as root or with sudo) or says in one line why those 3 tests will skip.
test: setup
	bash .ci/browser
	$(BIN)/python -m pytest -n $(JOBS) --dist worksteal --ignore=tests/benchmarks --durations=30
	$(BIN)/python -m pytest tests/benchmarks

docs: setup
	$(BIN)/python -m mkdocs build --strict

lint: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

clean:
	rm -rf runs/smoke .pytest_cache
