# Two entry points for a fresh machine: `make run` (whole pipeline) and `make test` (test suite).
# Each creates the virtualenv .venv and installs steerfuse with everything it needs.

PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test docs install lint format clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[train,dev]'
	touch $(STAMP)

install: $(STAMP)

run: $(STAMP)
	. $(BIN)/activate && dvc repro

test: $(STAMP)
	. $(BIN)/activate && python -m pytest -q --durations=25

# The docs site in site/ (strict: a broken link or anchor fails; not -q, which hides them).
docs: $(STAMP)
	. $(BIN)/activate && NO_MKDOCS_2_WARNING=1 mkdocs build --strict

lint: $(STAMP)
	$(BIN)/ruff format --check src tests && $(BIN)/ruff check src tests

format: $(STAMP)
	$(BIN)/ruff format src tests && $(BIN)/ruff check --fix src tests

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache site
