# gantrylab: the two quickstart commands, and docs and bench.  Each target
# creates the virtual environment when it is missing (or when pyproject.toml
# changed) and installs the package into it, with its test and docs extras
# (the test suite builds the documentation).  --no-compile: Python compiles a
# module when it is first imported, not the thousands no one imports.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
OUT    ?= out/report
# test processes (pytest-xdist); the expensive shared runs are computed once whatever the number
TEST_WORKERS ?= auto

.PHONY: reproduce test bench docs clean venv

venv: $(STAMP)

$(STAMP): pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "gantrylab needs Python >= 3.11, found " + sys.version.split()[0])'
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet --no-compile -e '.[test,docs]'
	touch $(STAMP)

reproduce: $(STAMP)
	MPLBACKEND=Agg $(BIN)/gantrylab reproduce --out $(OUT)

test: $(STAMP)
	MPLBACKEND=Agg $(BIN)/python -m pytest -n $(TEST_WORKERS) --dist loadfile $(PYTEST_ARGS)

bench: $(STAMP)
	MPLBACKEND=Agg $(BIN)/python benchmarks/run.py

# The documentation: HTML in docs/_build/html, then the pages' examples
# (doctest builder; it reuses the pages the HTML build parsed).
docs: $(STAMP)
	MPLBACKEND=Agg $(BIN)/python -m sphinx -b html -d docs/_build/doctrees docs docs/_build/html
	MPLBACKEND=Agg $(BIN)/python -m sphinx -b doctest -d docs/_build/doctrees docs docs/_build/doctest

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache docs/_build
