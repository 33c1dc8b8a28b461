# Two commands from an empty machine: `make demo` and `make test` (README quick start).
SHELL := /bin/bash
PYTHON ?= python3
VENV ?= .venv
STAMP := $(VENV)/.exo-installed
RUN := source ./env.sh &&

.PHONY: demo demo-session demo-teleop demo-teleop-zenoh demo-lockstep test browser-deps bench study urdf interfaces lock clean

$(STAMP): requirements.txt requirements.lock setup.py setup.cfg package.xml
	test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	scripts/install_venv.sh $(VENV)
	$(VENV)/bin/python -m pip install -q --no-deps --no-build-isolation -e .
	touch $(STAMP)

# the paper's transparency experiment (Fig. 9) on the 1 kHz loop against the mock: zero
# torque, then admittance + pd, pd_mo, rbf, 12 s each, recorded; prints the report's table
demo: $(STAMP)
	$(RUN) exo-teleop model --check
	rm -rf out/demo
	$(RUN) $(if $(TELEOP),exo-teleop bringup --teleop --duration 20 \
		--record out/demo/session --report out/demo/report --log-dir out/demo/logs,\
		exo-teleop experiment transparency --hardware mock --out out/demo)

# one 20 s session: admittance + pd_mo for 10 s, then off and zero torque
demo-session: $(STAMP)
	rm -rf out/demo_session
	$(RUN) exo-teleop bringup --duration 20 --switch-off 10 \
		--record out/demo_session/bag --report out/demo_session/report \
		--log-dir out/demo_session/logs

demo-teleop: $(STAMP)
	rm -rf out/demo_teleop/session
	$(RUN) exo-teleop bringup --teleop --duration 20 \
		--record out/demo_teleop/session --report out/demo_teleop/report \
		--log-dir out/demo_teleop/logs

# the same across the Zenoh link (a deployment and a router on 127.0.0.1, made by bringup)
demo-teleop-zenoh: $(STAMP)
	rm -rf out/demo_teleop_zenoh/session
	$(RUN) exo-teleop bringup --teleop --set teleop_bridge.remote=zenoh --duration 20 \
		--record out/demo_teleop_zenoh/session --report out/demo_teleop_zenoh/report \
		--log-dir out/demo_teleop_zenoh/logs

# the same session in lockstep (simulated time, deterministic, as fast as it goes)
demo-lockstep: $(STAMP)
	rm -rf out/demo_lockstep/session
	$(RUN) exo-teleop bringup --lockstep --rate 0 --duration 20 --switch-off 10 \
		--record out/demo_lockstep/session --report out/demo_lockstep/report \
		--log-dir out/demo_lockstep/logs

# Debian packages of the live view's browser test (Chromium, a virtual X display, ImageMagick's
# `import` for the screenshot); without root or network the test is skipped with the reason
BROWSER_PACKAGES := chromium xvfb xauth imagemagick
browser-deps:
	@if command -v chromium >/dev/null && command -v xvfb-run >/dev/null && \
		command -v import >/dev/null; then exit 0; fi; \
	install() { DEBIAN_FRONTEND=noninteractive apt-get install -y -q \
		--no-install-recommends $(BROWSER_PACKAGES) >/dev/null 2>&1; }; \
	if [ "$$(id -u)" = 0 ] && { install || { apt-get update -q >/dev/null 2>&1 && install; }; }; \
	then echo "browser-deps: installed $(BROWSER_PACKAGES)"; \
	else echo "browser-deps: could not install $(BROWSER_PACKAGES); the browser test is skipped"; fi

# the deterministic tests on two workers (lockstep sessions first, handed out one at a time:
# xdist's default first chunk of ~27 tests gave one worker every lockstep session), then the
# real-time ones alone, one at a time (they judge timing: nothing else may load the host
# meanwhile); a real-time test that fails is run once more and both outcomes are printed
test: $(STAMP) browser-deps
	$(RUN) ruff check exo_teleop test bench scripts
	$(RUN) python -m pytest -q -m 'not realtime' -n 2 --maxschedchunk 1 --durations=12; \
		deterministic=$$?; python -m pytest -q -raR -m realtime --reruns 1 --reruns-delay 2 \
		--durations=12; realtime=$$?; \
		test $$deterministic = 0 -a $$realtime = 0

bench: $(STAMP)
	$(RUN) python bench/bench_sim.py
	$(RUN) python bench/bench_devices.py
	$(RUN) python bench/bench_record.py
	$(RUN) python bench/bench_read.py
	$(RUN) python bench/bench_loop.py
	$(RUN) python bench/bench_teleop.py

study: $(STAMP)
	$(RUN) python -m exo_teleop.tools.study --out docs/figures

urdf: $(STAMP)
	$(RUN) exo-teleop urdf

# docs/interfaces.md and exo_teleop/interfaces.json from the nodes' declarations
interfaces: $(STAMP)
	$(RUN) python -m exo_teleop.tools.interfaces

# requirements.lock from requirements.txt (after changing a pin; this interpreter's resolution)
lock:
	$(PYTHON) scripts/lock_requirements.py

clean:
	rm -rf $(VENV) build install log *.egg-info
