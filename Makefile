# Developer entry points. Each target creates the virtual environment first if it is missing.
VENV   ?= .venv
PYTHON ?= python3
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: venv demo lint test bench reproduce clean

venv: $(STAMP)

$(STAMP): requirements.txt requirements-dev.txt requirements-runtime.txt requirements-plot.txt requirements-study.txt setup.py setup.cfg package.xml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV) || { echo "python3 -m venv failed: on Debian/Ubuntu run 'apt-get install python3-venv'" >&2; exit 1; }
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -r requirements-dev.txt
	$(PY) -m pip install -q --no-deps -e .
	@touch $(STAMP)

## demo: start the layout publisher and the planner node, print the first plan, plot it to out/
demo: $(STAMP)
	$(PY) scripts/demo.py --out out

## lint: mypy (strict on core/; setup.cfg [mypy]), ruff (ruff.toml) and the import contracts of the
## architecture (lint-imports, setup.cfg [importlinter]: which package may import what), in well under a minute
lint: $(STAMP)
	$(PY) -m mypy uav_cell_planner
	$(PY) -m ruff check .
	$(VENV)/bin/lint-imports --no-cache

## test: the whole test suite (real rclpy/DDS, MAVSDK autopilot, MCAP readers, colcon build): everything but
## the SITL flights on 2 workers (pytest-xdist, a test module per worker), then the flights alone (they keep
## time at a 10x speed-up, so they run with nothing else loading the machine)
test: $(STAMP)
	$(PY) -m pytest -q -m "not sitl" -n 2 --dist loadfile
	$(PY) -m pytest -q -m sitl

## bench: the planner, node, MAVLink and MCAP benchmarks (scripts that print figures, not tests)
bench: $(STAMP)
	$(PY) benchmarks/bench_plan.py
	$(PY) benchmarks/bench_node.py
	$(PY) benchmarks/bench_mavlink_upload.py
	$(PY) benchmarks/bench_mavlink_node.py
	$(PY) benchmarks/bench_mcap.py
	$(PY) benchmarks/bench_replan.py
	$(PY) benchmarks/bench_switch_latency.py
	$(PY) benchmarks/bench_sitl_flight.py

## reproduce: the paper's study into out/study
reproduce: $(STAMP)
	$(VENV)/bin/uav-cell-reproduce --out out/study

clean:
	rm -rf $(VENV) out build install log .pytest_cache
