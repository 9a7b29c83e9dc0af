# quad_mpc_ros: set-up, tests, demo and benchmarks. Every target creates .venv when missing.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp

.PHONY: setup test test-slow demo bench clean

setup: $(STAMP)

$(STAMP): requirements.txt requirements-test.txt setup.py setup.cfg package.xml tools/install_ros_layout.sh
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -r requirements.txt -r requirements-test.txt
	$(PY) -m pip install -q --no-deps -e .
	sh tools/install_ros_layout.sh $(VENV)
	touch $(STAMP)

test: $(STAMP)
	$(PY) -m pytest

test-slow: $(STAMP)
	$(PY) -m pytest -m slow

# The paper scenario through plant_node + mpc_node + recorder_node in lockstep, then the
# paper's figures again from the MCAP log alone.
demo: $(STAMP)
	$(VENV)/bin/quad-mpc demo --out runs/demo
	$(VENV)/bin/quad-mpc report runs/demo/flight.mcap --out runs/demo/report

bench: $(STAMP)
	$(PY) bench/run_all.py

# The figures of docs/ and docs/figures/figures.json, deterministically (a few minutes).
.PHONY: figures
figures: $(STAMP)
	$(VENV)/bin/quad-mpc figures --out docs/figures

clean:
	rm -rf $(VENV) build *.egg-info
