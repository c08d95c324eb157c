# Two entry points; each creates .venv and installs the project when needed.
#   make demo   runs the main job (installs the runtime only)
#   make test   runs the test suite (installs the test tools too)
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
RUNTIME_STAMP := $(VENV)/.runtime-installed
STAMP := $(VENV)/.installed

.PHONY: demo test bench lint clean

$(VENV)/bin/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(RUNTIME_STAMP): pyproject.toml | $(VENV)/bin/python
	$(BIN)/python -m pip install --quiet -e .
	$(BIN)/python -m compileall -q srl_planner > /dev/null  # bytecode once, as an installed package has
	touch $(RUNTIME_STAMP)

$(STAMP): pyproject.toml | $(VENV)/bin/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	$(BIN)/python -m compileall -q srl_planner > /dev/null
	touch $(STAMP) $(RUNTIME_STAMP)

demo: $(RUNTIME_STAMP)
	$(BIN)/srl-plan demo

test: $(STAMP)
	$(BIN)/python -m pytest -n 2 --dist loadfile

bench: $(STAMP)
	for f in benchmarks/bench_*.py; do $(BIN)/python $$f; done

lint: $(STAMP)
	$(BIN)/ruff check srl_planner tests examples benchmarks

clean:
	rm -rf $(VENV) build dist .pytest_cache
