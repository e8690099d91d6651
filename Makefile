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
	@$(MAKE) --no-print-directory chromium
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

# The viz tests render replay.html in headless Chromium. As root on Debian, `make test` installs
# Debian's package when it is missing; anywhere else it says in one line what to install.
CHROMIUM_COMMANDS ?= chromium chromium-browser
CHROMIUM_MISSING := make test: Chromium is missing: install it (Debian/Ubuntu: sudo apt-get \
install chromium), or the 4 viz tests that render in it fail
.PHONY: chromium
chromium:
	@for command in $(CHROMIUM_COMMANDS); do \
	  if command -v $$command >/dev/null 2>&1; then exit 0; fi; \
	done; \
	if [ "$$(id -u)" = 0 ] && [ -f /etc/debian_version ] && command -v apt-get >/dev/null 2>&1; then \
	  echo "make test: installing Debian's chromium for the viz tests (apt-get install chromium)"; \
	  export DEBIAN_FRONTEND=noninteractive; \
	  (apt-get update -qq && apt-get install -y -qq chromium >/dev/null) || echo "$(CHROMIUM_MISSING)"; \
	else \
	  echo "$(CHROMIUM_MISSING)"; \
	fi
