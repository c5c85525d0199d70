# robosand: two commands for a newcomer.
#   make test   creates .venv (if missing), installs robosand with its test extras, runs pytest
#   make demo   runs the main job on the digital twin and prints the report's path
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.robosand-installed
OUT    ?= out/demo

.PHONY: test demo bench install clean franka-sim

# franka-sim (the FCI simulator the Franka backend's tests run against) pins numpy 1.26.4: own venv
FRANKA_SIM_VENV  ?= .venv-franka-sim
FRANKA_SIM_STAMP := $(FRANKA_SIM_VENV)/.franka-sim-installed

$(PY):
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	@touch $(STAMP)

install: $(STAMP)

$(FRANKA_SIM_STAMP):
	$(PYTHON) -m venv $(FRANKA_SIM_VENV)
	$(FRANKA_SIM_VENV)/bin/python -m pip install --quiet 'franka-sim==1.1.7'
	@touch $(FRANKA_SIM_STAMP)

franka-sim: $(FRANKA_SIM_STAMP)

# The arm's tests run alone after the rest: the FCI wants its 1 kHz cycle answered on time, as on the
# real-time machine a real arm needs (docs/franka.md), not beside a second test worker on 2 cores.
test: $(STAMP) $(FRANKA_SIM_STAMP)
	$(PY) -m pytest -n 2 --dist loadfile --ignore=tests/test_franka.py --ignore=tests/test_mapaware_realtime.py
	$(PY) -m pytest tests/test_mapaware_realtime.py
	ROBOSAND_FRANKA_SIM=$(abspath $(FRANKA_SIM_VENV)) $(PY) -m pytest tests/test_franka.py

demo: $(STAMP)
	@$(VENV)/bin/robosand demo --out $(OUT)

# Benchmarks print small tables; they install the peers they compare against (mr_sim, Open3D).
bench: $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,bench]'
	@for b in bench/*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) $(FRANKA_SIM_VENV) out .pytest_cache .hypothesis
