# Every target creates the virtual environment .venv (and installs ffid with its test and dask
# extras into it) if needed.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
RUNS ?= 200
OUT ?= results

.PHONY: venv demo test test-slow test-all bench clean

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

## The default test run (fast tests).
test: venv
	$(BIN)/python -m pytest

## The slow tests (200-run Monte Carlo reproductions).
test-slow: venv
	$(BIN)/python -m pytest -m slow

## Everything CI runs.
test-all: test test-slow

clean:
	rm -rf $(VENV) results .pytest_cache .hypothesis
