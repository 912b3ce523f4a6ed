# Every target creates the virtual environment .venv (and installs ffid with its test and dask
# extras into it) if needed.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
RUNS ?= 200
OUT ?= results

DOCS_STAMP := $(VENV)/.installed-docs

.PHONY: venv demo test test-slow test-all bench clean docs docs-test

venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e ".[test,dask]"
	touch $(STAMP)

## The main job: reproduce the paper's case studies (figures, tables) into $(OUT)/
## (replacing the results of an earlier `make demo` there: --force).
demo: venv
	$(BIN)/ffid reproduce case1 --runs $(RUNS) --jobs 2 --out $(OUT)/case1 --force
	$(BIN)/ffid reproduce case2 --out $(OUT)/case2 --force
	$(BIN)/ffid reproduce mimo --out $(OUT)/mimo --force

## The default test run (fast tests).
test: venv
	$(BIN)/python -m pytest

## The slow tests (200-run Monte Carlo reproductions).
test-slow: venv
	$(BIN)/python -m pytest -m slow

## Everything CI runs.
test-all: test test-slow

## The documentation site, into docs/_build/html/ (installs the docs extra; warnings are errors).
docs: $(DOCS_STAMP)
	$(BIN)/python -m sphinx -W --keep-going -b html docs docs/_build/html

$(DOCS_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e ".[test,dask,docs]"
	touch $(DOCS_STAMP)

## The checks of the built documentation (headless Chromium).
docs-test: docs
	$(BIN)/python -m pytest -m docs tests/test_docs.py

clean:
	rm -rf $(VENV) results .pytest_cache .hypothesis docs/_build docs/api docs/auto_examples docs/sg_execution_times.rst
