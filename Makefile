# Two entry points; each creates .venv and installs the project when needed.
#   make demo   runs the main job
#   make test   runs the test suite
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench lint clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/srl-plan demo

test: $(STAMP)
	$(BIN)/python -m pytest -n 2 --dist loadfile

bench: $(STAMP)
	for f in benchmarks/bench_*.py; do $(BIN)/python $$f; done

lint: $(STAMP)
	$(BIN)/ruff check srl_planner tests examples benchmarks

clean:
	rm -rf $(VENV) build dist .pytest_cache
