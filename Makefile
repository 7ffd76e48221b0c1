# Fresh-machine entry points. `make demo` and `make test` both build .venv/ from nothing.
SHELL := /bin/bash
.SHELLFLAGS := -o pipefail -c
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export MPLBACKEND ?= Agg

.PHONY: setup demo test bench clean

$(BIN)/python:
	$(PY) -m venv $(VENV)

# Re-run whenever the requirements or setup.py change.
$(VENV)/.stamp: $(BIN)/python requirements.txt requirements-test.txt setup.py setup.cfg
	($(BIN)/pip install -q --disable-pip-version-check -r requirements.txt -r requirements-test.txt 2>&1; echo "pip-rc=$$?") | grep -v 'is ignored: it is neither' | tee .venv/pip.log | grep -v '^pip-rc=' || true
	grep -q '^pip-rc=0' .venv/pip.log
	$(BIN)/pip install -q --disable-pip-version-check --no-deps --no-build-isolation -e . 2>&1 | grep -v 'is ignored: it is neither' || true
	$(BIN)/python -c 'import admt_ros, rclpy'
	touch $@

setup: $(VENV)/.stamp

demo: setup
	$(BIN)/admt-ros reproduce continuum --json out/continuum.json --plots out/plots

test: setup
	$(BIN)/python -m pytest -q test

bench: setup
	for b in bench/bench_*.py; do $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) build install log out .pytest_cache
