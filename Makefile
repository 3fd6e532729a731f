# uwrl entry points. `make help` lists them.
SHELL := /bin/bash
VENV  := .venv
PY    := $(VENV)/bin/python
STAMP := $(VENV)/.installed
EXP   ?= quickstart
ARGS  ?=
RUN   ?=
EPISODE ?=
DATASET ?=
RUNS  ?=

.PHONY: help venv train sweep tune dataset eval replay bench depth-table obstacle-table arm-table quad-table test test-full clean

help:  ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  make %-10s %s\n", $$1, $$2}'

venv: $(STAMP)  ## build .venv (torch CPU build first, then the package)

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(VENV)/bin/pip install -q torch==2.13.0
	$(VENV)/bin/pip install -q -e '.[dev]'
	touch $(STAMP)

train: $(STAMP)  ## train one experiment: make train EXP=arm_dqn_a ARGS="seed=1"
	$(PY) -m uwrl.cli.train exp=$(EXP) $(ARGS)

sweep: $(STAMP)  ## Hydra multirun in parallel: make sweep EXP=arm_dqn_a ARGS="seed=0,1,2"
	$(PY) -m uwrl.cli.train --multirun exp=$(EXP) $(ARGS)

tune: $(STAMP)  ## hyperparameter search (Optuna TPE, trials on Ray): make tune EXP=auv_waypoint_ppo [SPACE=<conf/search name>] [ARGS="search.n_trials=8"]
	$(PY) -m uwrl.tune exp=$(EXP) $(if $(SPACE),search=$(SPACE),) $(ARGS)

dataset: $(STAMP)  ## record a perception dataset into data/<name>/: make dataset DATASET=underwater_small
	@test -n "$(DATASET)" || { echo "make dataset: set DATASET=<name> (fix: make dataset DATASET=underwater_small; presets in conf/dataset/)"; exit 2; }
	$(PY) -m uwrl.cli.dataset dataset=$(DATASET) $(ARGS)

eval: $(STAMP)  ## evaluate a run's last checkpoint: make eval RUN=outputs/arm_dqn_a/<time>
	@test -n "$(RUN)" || { echo "make eval: set RUN=<run dir> (fix: make eval RUN=outputs/<exp>/<timestamp>)"; exit 2; }
	$(PY) -m uwrl.cli.evaluate $(RUN) $(ARGS)

replay: $(STAMP)  ## list episodes, or write replay-ep<n>.rrd: make replay RUN=<run dir> EPISODE=3
	@test -n "$(RUN)" || { echo "make replay: set RUN=<run dir> (fix: make replay RUN=outputs/<exp>/<timestamp>)"; exit 2; }
	$(PY) -m uwrl.cli.replay $(RUN) $(if $(EPISODE),--episode $(EPISODE),) $(ARGS)

bench: $(STAMP)  ## performance suite: table + outputs/bench/bench.json
	$(PY) -m uwrl.cli.bench $(ARGS)

depth-table: $(STAMP)  ## depth methods on one test split (seed 000 Table 1): make depth-table [RUNS="<run> <run>"]
	$(PY) -m uwrl.cli.depth_table $(RUNS) $(ARGS)

obstacle-table: $(STAMP)  ## closed-loop pipelines on the same test episodes (markdown, JSON, reward curves)
	$(PY) -m uwrl.cli.obstacle_table $(ARGS)

arm-table: $(STAMP)  ## every arm agent (random ... expert) on the test episodes of seed 002's A, B, C (markdown, JSON, curves)
	$(PY) -m uwrl.cli.arm_table $(ARGS)

quad-table: $(STAMP)  ## seed 003's closed-loop pipelines (straight ... PPO) on the same forest test scenes (markdown, JSON, plot)
	$(PY) -m uwrl.cli.quad_table $(ARGS)

test: $(STAMP)  ## fast test suite (CI), one worker per core
	$(PY) -m pytest -n auto $(ARGS)

test-full: $(STAMP)  ## all tests, slow ones included
	$(PY) -m pytest -n auto -m "" $(ARGS)

clean:  ## remove outputs and caches (keeps .venv and data/)
	rm -rf outputs .pytest_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
