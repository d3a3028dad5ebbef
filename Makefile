# Two commands for a fresh machine (see README.md):
#   make run    set up .venv and run the main job (report and figures in results/)
#   make test   set up .venv and run the tests
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: run test bench clean

$(STAMP): requirements.txt setup.py setup.cfg package.xml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -r requirements.txt
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps -e .
	touch $(STAMP)

run: $(STAMP)
	$(PY) -m sea_diagnostics demo --out results

# First every layer below nodes/ with rclpy and the ROS message packages blocked (proving they
# need no ROS), then the node tests (marked ros).
test: $(STAMP)
	SEA_DIAGNOSTICS_NO_ROS=1 $(PY) -m pytest -q test --ignore=test/nodes
	$(PY) -m pytest -q test/nodes

bench: $(STAMP)
	$(PY) bench/run_all.py

clean:
	rm -rf $(VENV) results build install log *.egg-info
