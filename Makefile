# robosand: two commands for a newcomer.
#   make test   creates .venv (if missing), installs robosand with its test extras, runs pytest
#   make demo   runs the main job on the digital twin and prints the report's path
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.robosand-installed
OUT    ?= out/demo

.PHONY: test demo bench install clean

$(PY):
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	@touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -n 2 --dist loadfile

demo: $(STAMP)
	@$(VENV)/bin/robosand demo --out $(OUT)

# Benchmarks print small tables; they install the peers they compare against (mr_sim, Open3D).
bench: $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,bench]'
	@for b in bench/*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) out .pytest_cache .hypothesis
