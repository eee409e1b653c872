# microflight: `make test` and `make demo` work on a fresh machine with only Python 3.11+ and make.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
# MPLBACKEND=Agg: no screen on CI machines; figures are written to files.
export MPLBACKEND := Agg
# One BLAS thread: the matrices here are small, and threaded OpenBLAS on 2 busy cores is far slower.
export OPENBLAS_NUM_THREADS := 1

.PHONY: test demo lint bench clean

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

demo: $(VENV)/.installed
	$(BIN)/microflight compare

lint: $(VENV)/.dev-installed
	$(BIN)/ruff check .

bench: $(VENV)/.installed
	$(BIN)/python benchmarks/trajgen_scaling.py

clean:
	rm -rf $(VENV) out .pytest_cache
