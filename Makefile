# Two commands for a fresh machine:
#   make run    set up .venv from PyPI and run the main job into a new runs/study-<date>-<time>/
#               (ARGS="--scenarios ... --duration ...")
#   make test   set up .venv from PyPI and run the whole test suite
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# pytest-xdist workers of `make test` (1: serial); each worker claims its own ROS domain.
# Three on two cores: the node tests wait on DDS latency, and a third worker fills the waits.
TEST_WORKERS ?= 3

.PHONY: setup run test bench clean

setup: $(STAMP)

$(STAMP): requirements.txt setup.py
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet -r requirements.txt
	$(PY) -m pip install --quiet --no-deps -e .
	$(VENV)/bin/compile_kernels
	touch $(STAMP)

run: setup
	$(VENV)/bin/run_scenarios $(ARGS)

test: setup
	$(PY) -m pytest -q test $(if $(filter 1,$(TEST_WORKERS)),,-n $(TEST_WORKERS) --dist worksteal)

# the goal benches (bench/*.py), each beside BASELINE, each writing bench/results/<name>.json;
# then docs/performance.md from those files
BASELINE ?= HEAD
bench: setup
	$(PY) bench/bench_dynamics.py --baseline $(BASELINE)
	$(PY) bench/bench_plant.py --baseline $(BASELINE)
	$(PY) bench/bench_controller.py --baseline $(BASELINE)
	$(PY) bench/bench_loop.py --baseline $(BASELINE)
	$(PY) bench/bench_dds.py --baseline $(BASELINE)
	$(PY) bench/bench_startup.py --baseline $(BASELINE)
	$(PY) bench/bench_sweep.py
	$(PY) bench/bench_main_job.py
	$(PY) -m space_robot_impedance.tools.docs_pages

clean:
	rm -rf $(VENV) build install log *.egg-info
