# Fresh-machine entry points. `make demo` and `make test` both build .venv/ from nothing.
SHELL := /bin/bash
.SHELLFLAGS := -o pipefail -c
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
# Python writes its bytecode caches (__pycache__/, git-ignored) as usual: the suite starts some 200
# Python processes (nodes, launches, ros2 verbs), and with PYTHONDONTWRITEBYTECODE set (as some
# shells and containers do) each one compiled the package's modules again, and every pytest worker
# rewrote every test file's asserts again (about 0.15 s and 3 s of CPU: some 40 s of the suite's)
unexport PYTHONDONTWRITEBYTECODE
export MPLBACKEND ?= Agg

.PHONY: setup ros2-tools demo test bench clean node-deps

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

# The ROS 2 command-line tools (ros2 launch/param/service/topic, launch_ros) are not on PyPI:
# where ../shared/ros2-tools holds them as wheels, install them into .venv (once: a venv that
# already imports them is left alone; that folder may be read-only). A full ROS 2 install has
# them already; without either, the tests that run them skip (test/test_ros2_tools.py).
ROS2_TOOLS ?= ../shared/ros2-tools
ros2-tools: setup
	@if [ -x $(ROS2_TOOLS)/install.sh ] && ! { [ -x $(BIN)/ros2 ] && \
	    $(BIN)/python -c 'import ros2cli, ros2launch, ros2param, launch_ros' 2>/dev/null; }; then \
	  $(ROS2_TOOLS)/install.sh $(VENV); fi

demo: setup
	$(BIN)/admt-ros reproduce continuum --json out/continuum.json --plots out/plots

# Foxglove's own WebSocket protocol client (@foxglove/ws-protocol, pinned in test/js/package-lock.json)
# for test/test_foxglove.py and bench/bench_foxglove.py, into the git-ignored test/js/node_modules;
# without npm (or the registry) those tests skip with a one-line reason.
node-deps:
	@if ! command -v npm >/dev/null; then echo 'node-deps: npm not found: the Foxglove client tests will skip'; \
	elif [ -d test/js/node_modules/@foxglove/ws-protocol ] && [ test/js/node_modules/.package-lock.json -nt test/js/package-lock.json ]; then :; \
	else (cd test/js && npm ci --no-audit --no-fund --loglevel=error) || echo 'node-deps: npm ci failed: the Foxglove client tests will skip'; fi

# The suite runs in TEST_WORKERS pytest-xdist processes (--dist loadfile: a file's tests, and so its
# module fixtures and recorded bags, stay on one worker; every graph test holds its own ROS domain
# from the lock-file pool, so graphs never meet). Most of a serial run waits (discovery, nodes
# starting, subprocesses), so 4 workers on 2 cores overlap the waits. The numba kernels are compiled
# once before (admt-ros warmup, and test/warm_kernels.py for those only tests call), not in the
# workers. TEST_WORKERS=0: one process, as before.
TEST_WORKERS ?= 4
test: setup ros2-tools node-deps
	$(BIN)/admt-ros warmup
	$(BIN)/python test/warm_kernels.py
	$(BIN)/python -m pytest -q $(if $(filter 0,$(TEST_WORKERS)),,-n $(TEST_WORKERS) --dist loadfile) test

bench: setup node-deps
	for b in bench/bench_*.py; do $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) build install log out .pytest_cache test/js/node_modules
