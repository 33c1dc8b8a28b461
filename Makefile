# Two commands from an empty machine: `make demo` and `make test` (README quick start).
SHELL := /bin/bash
PYTHON ?= python3
VENV ?= .venv
STAMP := $(VENV)/.exo-installed
RUN := source ./env.sh &&

.PHONY: demo demo-teleop demo-lockstep test bench study urdf clean

$(STAMP): requirements.txt setup.py setup.cfg package.xml
	test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install -q -r requirements.txt
	$(VENV)/bin/python -m pip install -q --no-deps --no-build-isolation -e .
	touch $(STAMP)

# the real-time loop at 1 kHz (config/bringup.yaml), mock hardware, recorded and reported
demo: $(STAMP)
	$(RUN) exo-teleop model --check
	rm -rf out/demo/session
	$(RUN) exo-teleop bringup --duration 20 \
		$(if $(TELEOP),--teleop,--switch-off 10) \
		--record out/demo/session --report out/demo/report --log-dir out/demo/logs

demo-teleop: $(STAMP)
	rm -rf out/demo_teleop/session
	$(RUN) exo-teleop bringup --teleop --duration 20 \
		--record out/demo_teleop/session --report out/demo_teleop/report \
		--log-dir out/demo_teleop/logs

# the same session in lockstep (simulated time, deterministic, as fast as it goes)
demo-lockstep: $(STAMP)
	rm -rf out/demo_lockstep/session
	$(RUN) exo-teleop bringup --lockstep --rate 0 --duration 20 --switch-off 10 \
		--record out/demo_lockstep/session --report out/demo_lockstep/report \
		--log-dir out/demo_lockstep/logs

test: $(STAMP)
	$(RUN) ruff check exo_teleop test bench
	$(RUN) python -m pytest -q

bench: $(STAMP)
	$(RUN) python bench/bench_sim.py
	$(RUN) python bench/bench_devices.py
	$(RUN) python bench/bench_record.py
	$(RUN) python bench/bench_loop.py
	$(RUN) python bench/bench_teleop.py

study: $(STAMP)
	$(RUN) python -m exo_teleop.tools.study --out docs/figures

urdf: $(STAMP)
	$(RUN) exo-teleop urdf

clean:
	rm -rf $(VENV) build install log *.egg-info
