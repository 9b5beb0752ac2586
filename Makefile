# Fresh machine: `make demo` runs the main job, `make test` the tests. Both create .venv
# (Python 3.11) with the pinned dependencies first, when it is missing or out of date.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST

.PHONY: venv demo experiment test test-core test-cli lint bench bench-speed clean

venv: $(STAMP)

$(STAMP): requirements.txt requirements.lock setup.py
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip setuptools==68.2.2 wheel==0.43.0
	$(BIN)/python -m pip install --quiet -r requirements.txt -c requirements.lock
	# Our package, editable, without letting pip resolve dependencies.
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $(STAMP)

# The main job: simulator and controller as two ROS processes, lock-step, recorded to MCAP,
# then metrics and plot from the bag (runs/demo/). `make experiment` is the same without DDS.
demo: $(STAMP)
	rm -rf runs/demo
	$(BIN)/ssmr_demo --params config/paper_gamma8.yaml --lockstep --out runs/demo

experiment: $(STAMP)
	$(BIN)/ssmr_experiment --params config/paper_gamma8.yaml --duration 10 \
	    --control-rate 2000 --out runs/experiment

# Two workers (pytest-xdist), one test file at a time each: a file's fixtures stay together.
test: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 --dist loadfile test

# The pure-code tests only (no DDS, no Dask, no ros2 CLI, none of the slow ones): under a
# minute, for the edit-test loop. Markers: setup.cfg and test/conftest.py.
test-core: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 --dist loadfile -m "not ros and not dask and not cli and not slow" test

# Only the tests with the real ROS 2 CLI (SSMR_ROS2CLI=PREFIX, or ros2 on PATH; docs/development.md)
test-cli: $(STAMP)
	$(BIN)/python -m pytest -q -rs test/test_ros2cli.py

# Every benchmark with modest durations; tables printed, JSON in bench/results/.
bench: $(STAMP)
	$(BIN)/python bench/run_all.py

# The speed targets alone (closed loop against C, one run's start-up, sweeps on Dask).
bench-speed: $(STAMP)
	$(BIN)/python bench/run_all.py --only core startup sweep --out bench/results/issue20

lint: $(STAMP)
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) build install log runs *.egg-info
