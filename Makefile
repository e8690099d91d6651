# hrsm: the two commands a user types on a fresh machine are `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
# Each target installs only what it needs (editable, into the same .venv): `demo` and `urdf`
# the package, `test`/`lint`/`format` the test extra, `bench` the bench extra. One stamp per
# extra, so they compose: `make test` after `make demo` adds the test extra to the same .venv.
STAMP_PACKAGE := $(VENV)/.installed-package
STAMP_TEST := $(VENV)/.installed-test
STAMP_BENCH := $(VENV)/.installed-bench
STAMP := $(VENV)/.installed

.PHONY: install demo test lint format bench urdf clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP_PACKAGE): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(STAMP_TEST): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $@ $(STAMP_PACKAGE)

$(STAMP_BENCH): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[bench]"
	touch $@ $(STAMP_PACKAGE)

# everything, in one pip call (a developer's .venv)
$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[test,bench]"
	touch $@ $(STAMP_PACKAGE) $(STAMP_TEST) $(STAMP_BENCH)

install: $(STAMP)

demo: $(STAMP_PACKAGE)
	$(BIN)/hrsm demo

test: $(STAMP_TEST)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/hrsm urdf --check
	$(BIN)/python -m pytest

lint: $(STAMP_TEST)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: $(STAMP_TEST)
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

bench: $(STAMP_BENCH)
	$(BIN)/python -m benchmarks

urdf: $(STAMP_PACKAGE)
	$(BIN)/hrsm urdf --out urdf

clean:
	rm -rf $(VENV) runs .pytest_cache .ruff_cache
