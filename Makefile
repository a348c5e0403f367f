# Each target bootstraps .venv itself on a fresh machine (Python 3.11, pinned dependencies).
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DEV_STAMP := $(VENV)/.installed-dev
CLUSTER_STAMP := $(VENV)/.installed-cluster
MINARI_STAMP := $(VENV)/.installed-minari

.PHONY: demo test test-fast bench lint docs ui clean cluster minari

$(STAMP): pyproject.toml requirements.lock
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	# torch first, pinned: this exact version resolves to the CPU build; a looser spec pulls CUDA
	$(BIN)/pip install --quiet torch==2.13.0
	$(BIN)/pip install --quiet -r requirements.lock
	$(BIN)/pip install --quiet --no-deps -e .
	touch $(STAMP)

# optional extras, on top: Ray's dashboard and job server (`ray job submit`, a cluster's nodes),
# and Minari's reader (`harness demos import`)
$(CLUSTER_STAMP): $(STAMP) requirements-cluster.lock
	$(BIN)/pip install --quiet -r requirements-cluster.lock
	touch $(CLUSTER_STAMP)

$(MINARI_STAMP): $(STAMP) requirements-minari.lock
	$(BIN)/pip install --quiet -r requirements-minari.lock
	touch $(MINARI_STAMP)

cluster: $(CLUSTER_STAMP)

minari: $(MINARI_STAMP)

# the test and lint tools, and both extras (the tests use them); make demo does without them
$(DEV_STAMP): $(CLUSTER_STAMP) $(MINARI_STAMP) requirements-dev.lock
	$(BIN)/pip install --quiet -r requirements-dev.lock
	touch $(DEV_STAMP)

demo: $(STAMP)
	$(BIN)/harness demo

test: $(DEV_STAMP)
	$(BIN)/python -m pytest -q -n 2 --dist loadfile --no-loadscope-reorder

test-fast: $(DEV_STAMP)
	$(BIN)/python -m pytest -q -n 2 --dist loadfile --no-loadscope-reorder -m "not expensive"

bench: $(STAMP)
	$(BIN)/python benchmarks/feasibility_parallelism.py

docs: $(STAMP)
	$(BIN)/python -m harness.reference > docs/CONFIG.md.tmp && mv docs/CONFIG.md.tmp docs/CONFIG.md

lint: $(DEV_STAMP)
	$(BIN)/ruff check . && $(BIN)/ruff format --check . && $(BIN)/mypy

ui: $(STAMP)
	$(BIN)/harness ui

# removes the environment and everything the runs wrote: the MLflow store with Tune's state and
# the f-MDP cache (mlruns/), and the built demonstrations (data/); committed files stay
clean:
	rm -rf $(VENV) mlruns data .pytest_cache
