# quad_mpc_ros: set-up, tests, demo and benchmarks. Every target creates .venv when missing.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
# Ubuntu Noble's stack (ROS 2 Jazzy's platform): Python 3.12 with constraints-noble.txt.
# (the first python3.12 that runs: a pyenv shim without that version selected does not)
PYTHON312 ?= $(firstword $(foreach p,python3.12 $(wildcard $(HOME)/.pyenv/versions/3.12*/bin/python3.12),$(shell $(p) -c 'import sys; print(sys.executable)' 2>/dev/null)))
NOBLE_VENV ?= .venv-noble
NOBLE_STAMP := $(NOBLE_VENV)/.installed-stamp
# colcon workspace for `make test-colcon` (removed and rebuilt on every run)
COLCON_WS ?= build/colcon-ws
COLCON_VENV ?= $(COLCON_WS)/venv

.PHONY: setup test lint test-slow test-noble test-colcon spdx demo bench clean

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

# ruff (pyproject.toml [tool.ruff]) over the tree and mypy (pyproject.toml [tool.mypy]) over the package
lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy

test-slow: $(STAMP)
	$(PY) -m pytest -m slow

# The default suite on Ubuntu Noble's versions (numpy 1.26.4, scipy 1.11.4, PyYAML 6.0.1,
# matplotlib 3.7.3 for Noble's 3.6.3, which has no 3.12 wheel), every other pin as in
# requirements*.txt: tools/override_pins.py substitutes the pins of constraints-noble.txt.
$(NOBLE_STAMP): requirements.txt requirements-test.txt constraints-noble.txt setup.py setup.cfg package.xml tools/install_ros_layout.sh tools/override_pins.py
	@test -n "$(PYTHON312)" || { echo "test-noble: no python3.12 found; set PYTHON312=/path/to/python3.12" >&2; exit 1; }
	test -x $(NOBLE_VENV)/bin/python || $(PYTHON312) -m venv $(NOBLE_VENV)
	$(NOBLE_VENV)/bin/python -m pip install -q --upgrade pip
	$(PYTHON312) tools/override_pins.py constraints-noble.txt requirements.txt requirements-test.txt > $(NOBLE_VENV)/requirements-noble.txt
	$(NOBLE_VENV)/bin/python -m pip install -q -r $(NOBLE_VENV)/requirements-noble.txt -c constraints-noble.txt
	$(NOBLE_VENV)/bin/python -m pip install -q --no-deps -e .
	sh tools/install_ros_layout.sh $(NOBLE_VENV)
	touch $(NOBLE_STAMP)

test-noble: $(NOBLE_STAMP)
	$(NOBLE_VENV)/bin/python -c "import sys, numpy, scipy, matplotlib, yaml; print('noble stack: python', sys.version.split()[0], 'numpy', numpy.__version__, 'scipy', scipy.__version__, 'matplotlib', matplotlib.__version__, 'PyYAML', yaml.__version__)"
	$(NOBLE_VENV)/bin/python -m pytest -p no:cacheprovider

# colcon build + test in a throw-away workspace, as a ROS user would (tools/colcon_check.sh):
# plain and --symlink-install builds, colcon test, colcon test-result.
test-colcon:
	sh tools/colcon_check.sh $(COLCON_WS) $(PYTHON)

# SPDX licence + copyright line into every source file that lacks it (idempotent)
spdx:
	$(PYTHON) tools/add_spdx_headers.py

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
	rm -rf $(VENV) $(NOBLE_VENV) build *.egg-info
