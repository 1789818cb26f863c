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

# The extras: dev (tests), mjx (the MuJoCo tasks), gym (Gymnasium v4, the standard physics preset).
# Offscreen rendering on a CPU machine needs OSMesa (Debian: libosmesa6); installed where we are root.
install: $(PY)
	@if ! ldconfig -p 2>/dev/null | grep -q libOSMesa; then \
	  if command -v apt-get >/dev/null && [ "$$(id -u)" = 0 ]; then \
	    (apt-get update -qq && apt-get install -y -qq libosmesa6) >/dev/null || echo "note: could not install libosmesa6; rendering will not work"; \
	  else echo "note: install libosmesa6 (or set MUJOCO_GL=egl on a GPU machine) to render videos"; fi; \
	fi
	$(PY) -m pip install -q -e ".[dev,mjx,gym,eval]"

# Two test processes: while one compiles (single-threaded XLA), the other runs; worksteal hands the
# tests of a worker still busy to an idle one (durations range from 0.01 s to minutes). tests/conftest.py
# compiles at XLA's backend optimisation level 0 (compiling is most of the suite's time). On the
# 2-core machine like CI's, with cold compile and demo caches: 296 tests in 828 s (fresh clone, 2026-12-17;
# 273 tests took 1675.5 s at the default level on 2026-12-16). Later that day: 305 tests in 1302.6 s,
# over the budget. The slowest test, the tiny slope_hopper run, took 406 s alone, cold, both at the
# commit of the 828 s figure and after the multi-goal Ant changes (measured side by side). So those
# changes did not slow it; why the whole suite took longer was not found. The budget is 15 minutes:
# keep new tests small (few compilations).
TEST_WORKERS ?= 2
test:
	$(PY) -m pytest -n $(TEST_WORKERS) --dist worksteal

table2:
	$(PY) -m experiments.table2

bench:
	$(PY) -m experiments.bench seeds

clean:
	rm -rf $(VENV) .jax_cache .pytest_cache
