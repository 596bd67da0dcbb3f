# The two commands of the README: `make demo` and `make test`. Both set up .venv first.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
EXTRAS ?= dev,tensorboard,wandb,joblib,slurm

.PHONY: install demo test test-fast lint

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet -e '.[$(EXTRAS)]'
	touch $(STAMP)

install: $(STAMP)

# The main job on the built-in scene.
demo: $(STAMP)
	$(BIN)/pvlff-generate

# Lint and the whole suite, slow end-to-end tests included (what CI runs).
test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/pytest -m "slow or not slow"

# The fast tests only.
test-fast: $(STAMP)
	$(BIN)/pytest
