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
# tests of a worker still busy to an idle one (durations range from 0.01 s to minutes). Compiling is
# most of the suite's time; tests/conftest.py sets XLA's CPU flags for compiling fast (FAST_COMPILE_FLAGS,
# with why). On the 2-core machine like CI's, cold compile and demo caches (2026-12-17): 305 tests in
# 1302 s at backend level 0 alone, where an MJX step ran 60x slower than at the default; 310 tests in
# 734 s with the three flags (1418 s of test time over the two workers); `bash .ci/run` on a fresh clone:
# 310 tests in 721 s, 13 min 47 s with the install; on 2026-12-21, 313 tests in 659 s, 12 min 37 s with
# the install. The budget is 15 minutes: keep new tests small (few compilations).
TEST_WORKERS ?= 2
test:
	$(PY) -m pytest -n $(TEST_WORKERS) --dist worksteal

table2:
	$(PY) -m experiments.table2

bench:
	$(PY) -m experiments.bench seeds

clean:
	rm -rf $(VENV) .jax_cache .pytest_cache
