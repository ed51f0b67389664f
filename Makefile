# docirl: two commands do everything on a fresh machine:
#   make paper   # set up .venv, then render every figure and table (default BUDGET=cpu)
#   make test    # set up .venv, then unit tests + nbval regression of the notebooks
# Options: make paper BUDGET=smoke|cpu|paper DATASETS="hopper-medium-v2 ..." DEVICE=cpu|cuda
#          BACKEND=local|ray (RAY_ADDRESS=<cluster> implies ray; docs/cluster.md)
#          COMPUTE=all|none (none: render from the committed ledger alone; what it lacks is shown as not run)

SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
VENV_STAMP := $(VENV)/.installed
BUDGET ?= cpu
DATASETS ?=
DEVICE ?= cpu
# where the job grid runs (docirl.experiments.parallel): reaches the notebooks' kernels through the environment;
# results do not depend on it, so it is not part of the rules' file name
BACKEND ?= $(or $(DOCIRL_BACKEND),$(if $(RAY_ADDRESS),ray,local))
export DOCIRL_BACKEND := $(BACKEND)
# all: compute (and record) what the ledger lacks; none: compute nothing (docirl.ledger.compute_mode):
# IRL runs without a record are left out, a missing measurement stops the notebook naming it. An output
# rendered with none is left out of date, so the next `make paper` renders it again.
COMPUTE ?= $(or $(DOCIRL_COMPUTE),all)
export DOCIRL_COMPUTE := $(COMPUTE)
PKG_SOURCES := $(shell find docirl -name '*.py' -not -path '*/__pycache__/*' 2>/dev/null) pyproject.toml
# the behaviour policies' JSONs: new policies mean new stand-in data, so every report is redone
POLICY_ASSETS := $(wildcard docirl/policies/assets/*/*.json)
empty :=
space := $(empty) $(empty)
# one rules file per (budget, datasets, device) selection, so changing DATASETS regenerates the rules
RULES := .build/paper-$(BUDGET)-$(DEVICE)$(if $(strip $(DATASETS)),-$(subst $(space),+,$(strip $(DATASETS)))).mk
# the unit tests spread over the machine's cores (pytest-xdist); a test file stays on one worker, so module
# fixtures are built once; PYTEST_WORKERS=0 runs them in this process
PYTEST_WORKERS ?= auto
UNIT_FLAGS := -n $(PYTEST_WORKERS) --dist loadfile
NBVAL_FLAGS := --nbval-lax --nbval-current-env --nbval-sanitize-with notebooks/nbval_sanitize.cfg --nbval-cell-timeout 900

.PHONY: paper test unit nbval lab behaviour-policies bench clean help

help:
	@sed -n '1,6p' Makefile

# The venv is (re)built when missing or older than requirements.txt / pyproject.toml.
$(VENV_STAMP): requirements.txt pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements.txt
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $@

PIPELINE_ARGS = --budget $(BUDGET) --datasets "$(DATASETS)" --device $(DEVICE)

# Written to a temporary name and renamed only on success; on failure (e.g. BUDGET=nope) neither
# the temporary nor a stale rules file is left, and `paper` below ends with the reason.
$(RULES): $(VENV_STAMP) $(PKG_SOURCES) $(wildcard notebooks/*.ipynb) $(wildcard reports/*/notebooks/*.inputs.json)
	@mkdir -p .build
	$(PY) -m docirl.pipeline makefile $(PIPELINE_ARGS) > $@.tmp || { rm -f $@.tmp $@; exit 1; }
	mv $@.tmp $@

-include $(RULES)

# (make remakes the included $(RULES) before anything else; when that failed it does not exist)
paper: $(VENV_STAMP)
	$(if $(wildcard $(RULES)),,$(error make paper: $(or $(shell $(PY) -m docirl.pipeline check $(PIPELINE_ARGS) 2>&1),could not write $(RULES): see the error above)))
	$(MAKE) --no-print-directory paper-outputs BUDGET=$(BUDGET) DATASETS="$(DATASETS)" DEVICE=$(DEVICE) BACKEND=$(BACKEND) COMPUTE=$(COMPUTE)
	$(PY) -m docirl.pipeline index --budget $(BUDGET)

paper-outputs: $(PAPER_OUTPUTS)

# the notebooks' regression runs compute everything at smoke with the ledger off (DOCIRL_LEDGER empty):
# they neither read nor write ledger/ (its read path has unit tests)
# (and compute it all: COMPUTE never reaches the tests)
test: $(VENV_STAMP)
	DOCIRL_COMPUTE=all $(PY) -m pytest $(UNIT_FLAGS) tests
	DOCIRL_COMPUTE=all DOCIRL_LEDGER= $(PY) -m pytest $(NBVAL_FLAGS) notebooks

unit: $(VENV_STAMP)
	DOCIRL_COMPUTE=all $(PY) -m pytest $(UNIT_FLAGS) tests

nbval: $(VENV_STAMP)
	DOCIRL_COMPUTE=all DOCIRL_LEDGER= $(PY) -m pytest $(NBVAL_FLAGS) notebooks

# Jupyter refuses to start as root without --allow-root (containers often run as root)
# LAB_ARGS: more options for jupyter lab (e.g. --no-browser --port=8890); as root it adds --allow-root
LAB_ARGS ?=
lab: $(VENV_STAMP)
	$(VENV)/bin/jupyter lab --notebook-dir=notebooks $(LAB_ARGS) $(if $(filter 0,$(shell id -u)),--allow-root)

# Trains (or resumes from the committed behaviour_runs/<task>/ state, copied on first use) SAC for 1M
# steps per task, then selects the expert and medium policies into docirl/policies/assets/. Hours of
# CPU per task. The training state it writes goes to $(BEHAVIOUR_RUNS), outside git (runs/ is ignored):
# a re-selection commits the assets only (behaviour_runs/README.md).
BEHAVIOUR_RUNS ?= runs/behaviour
behaviour-policies: $(VENV_STAMP)
	for task in hopper halfcheetah walker2d ant; do \
	  test -d $(BEHAVIOUR_RUNS)/$$task || { mkdir -p $(BEHAVIOUR_RUNS) && cp -r behaviour_runs/$$task $(BEHAVIOUR_RUNS)/$$task; } && \
	  $(PY) -m docirl.policies.train --task $$task --out $(BEHAVIOUR_RUNS)/$$task --steps 1000000 && \
	  $(PY) -m docirl.policies.select --task $$task --run $(BEHAVIOUR_RUNS)/$$task --prune || exit 1; \
	done

# every benchmark but bench/make_test.py, which times `make test` itself
bench: $(VENV_STAMP)
	for script in $(filter-out bench/make_test.py,$(wildcard bench/*.py)); do $(PY) $$script || exit 1; done

# Removes build byproducts only; never results/ or reports/.
clean:
	rm -rf .build .pytest_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
