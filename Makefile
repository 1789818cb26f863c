# Two commands set up and check everything: `make install`, then `make test`.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
# One persistent XLA compile cache shared by the test processes.
export JAX_COMPILATION_CACHE_DIR ?= $(CURDIR)/.jax_cache
export JAX_PLATFORMS ?= cpu

.PHONY: install test table2 bench clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip

install: $(PY)
	$(PY) -m pip install -q -e ".[dev,mjx]"

test:
	$(PY) -m pytest

table2:
	$(PY) -m experiments.table2

bench:
	$(PY) -m experiments.bench seeds

clean:
	rm -rf $(VENV) .jax_cache .pytest_cache
