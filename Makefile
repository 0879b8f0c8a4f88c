# varauto: `make run` starts the app, `make test` runs lint, the type check and the whole test
# suite.
# Both install everything first (the virtual environment, the package with its dev and ray
# extras, CHOLMOD when it builds, and Debian's chromium).
PYTHON ?= python3
VENV   ?= .venv
PORT   ?= 8000
HOST   ?= 127.0.0.1
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: install cholmod run test lint typecheck docs bench browser clean constraints

install: $(STAMP) cholmod

# constraints.txt pins every dependency to the versions the tests last passed with, so a
# new release (a drifted Starlette, say) cannot break a fresh install unseen.
$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[dev,ray]'
	$(BIN)/varauto compile  # numba's kernels, once: no first run sits silent compiling
	touch $(STAMP)

# Re-pin after changing dependencies and seeing `make test` pass (review the diff).
constraints: install
	{ sed -n '1,2p' constraints.txt; $(BIN)/python -m pip freeze --exclude-editable \
	  | grep -v '^pip==' | sed 's/+cpu$$//'; } > constraints.txt.new
	mv constraints.txt.new constraints.txt

# The CHOLMOD backend of the harmonic fields (optional, GPL: see the README's licence section):
# Debian's SuiteSparse and OpenBLAS, then scikit-sparse built against them. When any step
# fails (no apt, no sudo, no compiler) the install still succeeds and the fields use SuperLU.
CHOLMOD_DEBS := libsuitesparse-dev libopenblas0-pthread
cholmod: $(STAMP)
	@$(BIN)/python -c 'import sksparse.cholmod' 2>/dev/null || { \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  { dpkg -s $(CHOLMOD_DEBS) >/dev/null 2>&1 || { $$SUDO apt-get update -qq && \
	    DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq $(CHOLMOD_DEBS); }; } && \
	  $(BIN)/python -m pip install --quiet -c constraints.txt -e '.[dev,ray,cholmod]' && \
	  $(BIN)/python -c 'import sksparse.cholmod'; } || \
	  echo "CHOLMOD is not installed: the harmonic fields use SuperLU (slower, same fields)."

# Debian's chromium for the browser tests; Playwright drives it (no browser download).
browser:
	@command -v chromium >/dev/null 2>&1 || { \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq chromium; }

run: install
	$(BIN)/varauto serve --host $(HOST) --port $(PORT)

lint: install
	$(BIN)/ruff check src tests

# The package ships py.typed: its annotations are checked ([tool.mypy] in pyproject.toml).
typecheck: install
	$(BIN)/python -m mypy src/varauto

# The API reference from the docstrings, with docs/*.md, into build/site (strict: a broken
# reference fails the build).
docs: install
	$(BIN)/python -m mkdocs build --strict --quiet

test: install browser lint typecheck docs
	$(BIN)/python -m pytest -q

# Every benchmark, its JSON next to docs/benchmarks.md (a few minutes; figures are not asserted).
bench: install
	$(BIN)/varauto bench harmonic --json docs/bench-harmonic.json
	$(BIN)/varauto bench learn --json docs/bench-learn.json
	$(BIN)/varauto bench web --json docs/bench-web.json
	$(BIN)/varauto bench startup --json docs/bench-startup.json
	$(BIN)/varauto bench backends --json docs/bench-backends.json
	$(BIN)/varauto bench building building --json docs/bench-building.json

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .mypy_cache build src/*.egg-info
