# microflight: `make test` and `make demo` work on a fresh machine with only Python 3.11+ and make.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
# MPLBACKEND=Agg: no screen on CI machines; figures are written to files.
export MPLBACKEND := Agg
# One BLAS thread: the matrices here are small, and threaded OpenBLAS on 2 busy cores is far slower.
export OPENBLAS_NUM_THREADS := 1

.PHONY: test demo lint bench bench-full clean docs docs-check notebooks

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# Re-install whenever pyproject.toml changes ("creates or updates .venv").
$(VENV)/.dev-installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	$(BIN)/python -m ipykernel install --sys-prefix --name python3 >/dev/null
	touch $@

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

test: $(VENV)/.dev-installed
	$(BIN)/ruff check .
	$(BIN)/python -m pytest

$(VENV)/.notebooks-installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[notebooks]'
	touch $@

# JupyterLab on the notebooks, figures inline (the Agg backend exported above is for CI only).
notebooks: $(VENV)/.notebooks-installed
	env -u MPLBACKEND $(BIN)/jupyter lab notebooks/

demo: $(VENV)/.installed
	$(BIN)/microflight compare

lint: $(VENV)/.dev-installed
	$(BIN)/ruff check .

# Every benchmark (benchmarks/NAME.py, see benchmarks/_harness.py) in its short --quick run; each
# also writes its figures, baselines and the machine to out/bench/NAME.json.  `make bench-full`
# runs them at their full sizes (tens of minutes; the figures quoted in the README).
BENCHMARKS := $(sort $(filter-out benchmarks/_%,$(wildcard benchmarks/*.py)))
bench: $(VENV)/.installed
	@mkdir -p out/bench
	@set -e; for b in $(BENCHMARKS); do n=$$(basename $$b .py); echo "== $$n --quick"; \
	  $(BIN)/python $$b --quick --json out/bench/$$n.json; done

bench-full: $(VENV)/.installed
	@mkdir -p out/bench
	@set -e; for b in $(BENCHMARKS); do n=$$(basename $$b .py); echo "== $$n"; \
	  $(BIN)/python $$b --json out/bench/$$n.json; done

# The documentation site: warnings are errors, every cross-reference must resolve (-W -n).
# Notebooks are executed through jupyter-cache (docs/_build/.jupyter_cache); the reproduce table,
# the compare figure and the animations are flown during the build (docs/_ext/microflight_docs.py).
SPHINXOPTS ?= -W --keep-going -n -q
docs: $(VENV)/.dev-installed
	$(BIN)/python -m sphinx $(SPHINXOPTS) -b html docs docs/_build/html
	@echo "site: docs/_build/html/index.html"

# Opens built pages in headless Chromium (Debian's chromium + chromium-driver; not run by `test`).
docs-check: $(VENV)/.dev-installed
	$(BIN)/python docs/check_site.py docs/_build/html --screenshots docs/_build/screenshots

clean:
	rm -rf $(VENV) out .pytest_cache docs/_build docs/generated
