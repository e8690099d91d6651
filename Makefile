# hrsm: the two commands a user types on a fresh machine are `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint format bench urdf clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[test,bench]"
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/hrsm demo

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/hrsm urdf --check
	@$(MAKE) --no-print-directory chromium
	$(BIN)/python -m pytest

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: $(STAMP)
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

bench: $(STAMP)
	$(BIN)/python -m benchmarks

urdf: $(STAMP)
	$(BIN)/hrsm urdf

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
