# hrc-bench: one command each for the main job and the tests, on a fresh machine.
#   make smoke   set up, build the demonstrations, train and evaluate the reference baselines at
#                the smoke budget, and print the leaderboard tables (a few minutes on 2 cores)
#   make test    set up and run the test suite (what CI runs)
#   make full    the same as smoke at the full budget, published to leaderboards/

PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
SEEDS  ?= 0-4          # train seeds of `make full` (the task card's five)
SMOKE_SEEDS ?= 0-2     # `make smoke` trains three, to stay within a few minutes on two cores
JOBS   ?= auto         # processes `make test` runs the tests in (one per core)
TASK   := HRC/LetterAssembly-v0
WAREHOUSE := HRC/WarehouseCollect-v0
STATION := HRC/StationAssistSmall-v0
COBOT  := HRC/CobotPickPlace-v0
TELEOP := HRC/TeleopAssist-v0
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

smoke: setup
	$(BIN)/hrc-bench datasets build --task $(TASK)
	$(BIN)/python baselines/dqfd.py --task $(TASK) --seeds $(SMOKE_SEEDS) --budget smoke --out runs/smoke
	$(BIN)/python baselines/dqfd.py --algo dqn --task $(TASK) --seeds $(SMOKE_SEEDS) --budget smoke --out runs/smoke
	$(BIN)/python baselines/anchors.py --task $(TASK) --out runs/smoke
	$(BIN)/python baselines/td3.py --task $(WAREHOUSE) --budget smoke --out runs/smoke
	$(BIN)/python baselines/td3_human.py --task $(WAREHOUSE) --budget smoke --out runs/smoke
	$(BIN)/python baselines/anchors.py --task $(WAREHOUSE) --out runs/smoke
	$(BIN)/hrc-bench datasets build --task $(STATION)
	$(BIN)/python baselines/cnn.py --task $(STATION) --train D1 --val D3 --test D4 --budget smoke --seeds 0 --out runs/smoke
	$(BIN)/python baselines/cnn.py --task $(STATION) --reference hold random oracle --out runs/smoke
	$(BIN)/hrc-bench datasets build --task $(COBOT)
	$(BIN)/python baselines/cql_sac.py --task $(COBOT) --dataset mixed --seeds 0 --budget smoke --out runs/smoke
	$(BIN)/python baselines/tqc_her.py --task $(TELEOP) --mode reach --seeds 0 --budget smoke --out runs/smoke
	$(BIN)/hrc-bench leaderboard build --submissions runs/smoke/submissions --out runs/smoke/leaderboard --print

full: setup
	$(BIN)/hrc-bench datasets build --task $(TASK)
	$(BIN)/python baselines/dqfd.py --task $(TASK) --seeds $(SEEDS) --budget full --out runs/full --publish
	$(BIN)/python baselines/dqfd.py --algo dqn --task $(TASK) --seeds $(SEEDS) --budget full --out runs/full --publish
	$(BIN)/python baselines/anchors.py --task $(TASK) --out runs/full --publish
	$(BIN)/python baselines/td3.py --task $(WAREHOUSE) --budget full --out runs/full --publish
	$(BIN)/python baselines/td3_human.py --task $(WAREHOUSE) --budget full --out runs/full --publish
	$(BIN)/python baselines/anchors.py --task $(WAREHOUSE) --out runs/full --publish
	$(BIN)/hrc-bench datasets build --task $(STATION)
	$(BIN)/python baselines/cnn.py --task $(STATION) --reference hold random oracle --out runs/full --publish
	$(BIN)/python baselines/cnn.py --task $(STATION) --train D1 --val D3 --test D4 --budget full --out runs/full --publish
	$(BIN)/python baselines/cnn.py --task $(STATION) --train D1 D2 --val D3 --test D4 --budget full --out runs/full --publish
	$(BIN)/hrc-bench datasets build --task $(COBOT)
	$(BIN)/python baselines/cql_sac.py --task $(COBOT) --dataset mixed --seeds $(SEEDS) --budget full --out runs/full --publish
	$(BIN)/python baselines/cql_sac.py --algo sac --task $(COBOT) --dataset mixed --seeds $(SEEDS) --budget full --out runs/full --publish
	$(BIN)/python baselines/cql_sac.py --algo bc --task $(COBOT) --dataset mixed --seeds $(SEEDS) --budget full --out runs/full --publish
	$(BIN)/python baselines/anchors.py --task $(COBOT) --out runs/full --publish
	$(BIN)/python baselines/tqc_her.py --task $(TELEOP) --mode reach --seeds $(SEEDS) --budget full --out runs/full --publish
	$(BIN)/python baselines/tqc_her.py --task $(TELEOP) --mode pick_and_place --references-only --budget full --out runs/full --publish
	$(BIN)/hrc-bench leaderboard build --print
	$(BIN)/python baselines/plot_letter_assembly.py --runs runs/full --out docs/letter_assembly_training.png
	$(BIN)/python baselines/plot_warehouse_collect.py --runs runs/full --out docs/warehouse_collect_training.png
	$(BIN)/hrc-bench compare leaderboards/submissions/cql_sac_mixed_cobot_pick_place_full.json \
	  leaderboards/submissions/sac_mixed_cobot_pick_place_full.json --out leaderboards/cobot_pick_place_cql_vs_sac.json
	$(BIN)/python baselines/plot_cobot_pick_place.py --results leaderboards/submissions --out docs/cobot_pick_place_training.png

# The tests spread over the cores (pytest-xdist); the speed benchmarks then run alone, as they
# time the machine. `JOBS=0 make test` runs the tests in this one process.
test: setup
	$(BIN)/python -m pytest -n $(JOBS) --ignore=tests/benchmarks
	$(BIN)/python -m pytest tests/benchmarks

docs: setup
	$(BIN)/python -m mkdocs build --strict

lint: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

clean:
	rm -rf runs/smoke .pytest_cache
