# Two commands from an empty machine: `make demo` and `make test` (README quick start).
SHELL := /bin/bash
PYTHON ?= python3
VENV ?= .venv
STAMP := $(VENV)/.exo-installed
RUN := source ./env.sh &&

.PHONY: demo test bench study urdf clean

$(STAMP): requirements.txt setup.py setup.cfg package.xml
	test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install -q -r requirements.txt
	$(VENV)/bin/python -m pip install -q --no-deps --no-build-isolation -e .
	touch $(STAMP)

demo: $(STAMP)
	$(RUN) exo-teleop model --check
	$(RUN) exo-teleop model --q 0,0.3,0,0.6 --qd 0.2,0.1,-0.1,0.3
	$(RUN) exo-teleop sim transparency-compare --duration 8 --plot out/demo

test: $(STAMP)
	$(RUN) ruff check exo_teleop test bench
	$(RUN) python -m pytest -q

bench: $(STAMP)
	$(RUN) python bench/bench_sim.py
	$(RUN) python bench/bench_devices.py
	$(RUN) python bench/bench_record.py

study: $(STAMP)
	$(RUN) python -m exo_teleop.tools.study --out docs/figures

urdf: $(STAMP)
	$(RUN) exo-teleop urdf

clean:
	rm -rf $(VENV) build install log *.egg-info
