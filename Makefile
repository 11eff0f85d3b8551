# Two commands a newcomer needs: `make gui` and `make test`. Each one creates
# .venv on first use and installs the project with its dev dependencies.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.taskspec-installed

.PHONY: install test test-fast demo gui bench clean

install: $(STAMP)

# The build's own requirements (pyproject's [build-system]) go in first, so that the compiled tick
# (setup.py, solver/native/src/tick.cpp) is built against the venv's own Pinocchio headers without a
# second, isolated environment for the build; a change to the C++ rebuilds it.
$(STAMP): pyproject.toml setup.py solver/native/src/tick.cpp solver/native/src/qp_level.cpp solver/native/src/qp_level.hpp
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q 'setuptools>=70.1' wheel 'pybind11>=2.12' 'pin>=4.1,<5' 'cmeel-eigen>=3.4' 'piqp>=0.7' 'daqp>=0.10'
	$(PY) -m pip install -q --no-build-isolation -e '.[dev,ray]'
	touch $(STAMP)

# The whole suite: everything but the browser tests in two processes (-n 2), then the browser
# tests alone (each drives a Chromium of its own; they wait on page state, never on time).
test: $(STAMP)
	$(PY) -m pytest -q -n 2 -m "not browser"
	$(PY) -m pytest -q -m browser

# Everything but the browser tests and the slow tier (long simulations, soaks, the wheel install).
test-fast: $(STAMP)
	$(PY) -m pytest -q -n 2 -m "not browser and not slow"

demo: $(STAMP)
	$(VENV)/bin/taskspec run saved_tasks/seam_following.json --out out/seam_following

gui: $(STAMP)
	$(VENV)/bin/taskspec gui

bench: $(STAMP)
	$(PY) bench/bench_vs_pink.py

clean:
	rm -rf out build *.egg-info
