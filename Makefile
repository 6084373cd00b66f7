# Set-up on a fresh machine is two commands: `make demo` and `make test`.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
export MPLBACKEND := Agg

.PHONY: demo test venv bench lint clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# Installs the package (runtime dependencies only) and runs the main job on the default element.
demo: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	$(BIN)/selaxis demo --out docs/images

# Installs with the test extras and runs the whole suite.
test: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[test]"
	$(BIN)/python -m pytest

bench: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	$(BIN)/python benchmarks/statics.py
	$(BIN)/python benchmarks/workspace.py
	$(BIN)/python benchmarks/calibration.py
	$(BIN)/python -m pip install --quiet -e ".[dynamics]"
	$(BIN)/python benchmarks/dynamics.py

lint: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	$(BIN)/ruff check src tests benchmarks examples
	$(BIN)/mypy

clean:
	rm -rf $(VENV) selaxis-demo .pytest_cache build src/*.egg-info
