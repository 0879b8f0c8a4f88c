# varauto: `make run` starts the app, `make test` runs lint and the whole test suite.
# Both install everything first (the virtual environment, the package with its dev and ray
# extras, and Debian's chromium).
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: install run test lint bench browser clean

install: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev,ray]'
	touch $(STAMP)

# Debian's chromium for the browser tests; Playwright drives it (no browser download).
browser:
	@command -v chromium >/dev/null 2>&1 || { \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq chromium; }

run: install
	$(BIN)/varauto serve

lint: install
	$(BIN)/ruff check src tests

test: install browser lint
	$(BIN)/python -m pytest -q

# Every benchmark, its JSON next to docs/benchmarks.md (a few minutes; figures are not asserted).
bench: install
	$(BIN)/varauto bench harmonic --json docs/bench-harmonic.json
	$(BIN)/varauto bench learn --json docs/bench-learn.json
	$(BIN)/varauto bench web --json docs/bench-web.json

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache build src/*.egg-info
