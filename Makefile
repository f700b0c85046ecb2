# calwatch developer entry points. `make test` and `make demo` work on a fresh machine: they
# create the virtual environment (and the npm test reader) on first use.
PYTHON ?= python3
VENV   ?= .venv
BIN     = $(VENV)/bin
STAMP   = $(VENV)/.calwatch-installed
JS      = tests/js

.PHONY: setup test lint typecheck imports pytest bench demo clean

setup: $(STAMP) $(JS)/node_modules/.stamp

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $@

# The independent MCAP reader (@mcap/core) used by the pick-log tests; pinned by package-lock.json.
$(JS)/node_modules/.stamp: $(wildcard $(JS)/package-lock.json)
	if [ -f $(JS)/package-lock.json ]; then cd $(JS) && npm ci --no-audit --no-fund --silent; fi
	mkdir -p $(JS)/node_modules && touch $@

# What CI runs, in this order: format, lint, types, layer contracts, tests.
test: setup lint typecheck imports pytest

lint:
	$(BIN)/ruff format --check .
	$(BIN)/ruff check .

typecheck:
	$(BIN)/mypy

imports:
	$(BIN)/lint-imports

pytest:
	$(BIN)/pytest -q

bench: setup
	$(BIN)/python -m tests.benchmarks

demo: setup
	$(BIN)/calwatch demo

clean:
	rm -rf $(VENV) $(JS)/node_modules .pytest_cache .mypy_cache .ruff_cache
