# navdata — the two commands of the README:
#   make demo   set up and run the main job on its embedded defaults
#   make test   set up and run the tests (what .ci/run calls)
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.navdata-installed
DEMO_ARGS ?=

.PHONY: setup demo demo-small test lint lerobot-env bench clean

setup: $(STAMP)

# torch first, pinned: it is a CPU build on local disk; an open range pulls a multi-GB CUDA build.
$(STAMP): pyproject.toml setup.py
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q torch==2.13.0
	$(BIN)/python -m pip install -q -e ".[dev,train,dist,eval,viz,ros]"
	touch $(STAMP)

# the whole pipeline in miniature (baselines/demo.py); `navdata demo` is its navdata-only part
demo: setup
	$(BIN)/python -m baselines.demo --out out/demo $(DEMO_ARGS)

demo-small: setup
	$(BIN)/python -m baselines.demo --small --out out/demo-small

lerobot-env: setup
	bash scripts/lerobot_env.sh

lint: setup
	$(BIN)/ruff check .

test: setup lerobot-env lint
	NAVDATA_STRICT_SKIPS=1 $(BIN)/python -m pytest

bench: setup
	$(BIN)/python -m pip install -q -e ".[bench]"
	$(BIN)/python benchmarks/sim_throughput.py
	$(BIN)/python benchmarks/expert_throughput.py
	$(BIN)/python benchmarks/expert_quality.py
	$(BIN)/python benchmarks/dataset_throughput.py
	$(BIN)/python benchmarks/eval_throughput.py
	$(BIN)/python benchmarks/viz_throughput.py
	$(BIN)/python benchmarks/train_throughput.py
	$(BIN)/python benchmarks/replay_throughput.py
	$(BIN)/python benchmarks/map_import.py
	$(BIN)/python benchmarks/physics_throughput.py
	$(BIN)/python benchmarks/render_throughput.py

clean:
	rm -rf out .pytest_cache
