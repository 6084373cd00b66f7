# Set-up on a fresh machine is two commands: `make demo` and `make test`.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
export MPLBACKEND := Agg

.PHONY: demo test venv bench lint clean browser coverage

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# Installs the package (runtime dependencies only) and runs the main job on the default element.
demo: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	$(BIN)/selaxis demo --out docs/images

# Installs with the test extras and runs the whole suite.
test: $(BIN)/python browser
	$(BIN)/python -m pip install --quiet -e ".[test]"
	$(BIN)/python -m pytest

# Headless Chromium for the explorer's browser tests: Debian's package, installed when missing and
# running as root (CI); otherwise those tests skip and say why. Playwright drives it (test extra);
# its own browser download is never used.
browser:
	@command -v chromium >/dev/null 2>&1 || [ "$$(id -u)" != 0 ] || ! command -v apt-get >/dev/null 2>&1 || \
	  { echo "installing chromium (apt-get) for the browser tests"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; } || \
	  echo "could not install chromium: the explorer's browser tests will skip"

bench: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	$(BIN)/python benchmarks/statics.py
	$(BIN)/python benchmarks/gravity.py
	$(BIN)/python benchmarks/workspace.py
	$(BIN)/python benchmarks/calibration.py
	$(BIN)/python -m pip install --quiet -e ".[dynamics]"
	$(BIN)/python benchmarks/dynamics.py

# Line coverage of src/selaxis by the whole suite (pytest-cov, dev extra), missing lines listed.
coverage: $(BIN)/python browser
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	$(BIN)/python -m pytest --cov=selaxis --cov-report=term-missing:skip-covered

lint: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	$(BIN)/ruff check src tests benchmarks examples
	$(BIN)/mypy

clean:
	rm -rf $(VENV) selaxis-demo .pytest_cache build src/*.egg-info
