# `make test` and `make demo` each set up .venv from nothing (idempotent: the stamp is
# rebuilt only when pyproject.toml changes).
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: test lint demo demo-ros2 ros2-sim-test faults fuzz bench clean conformance

$(STAMP): pyproject.toml
	@# The RealSense wheel needs Debian's libusb-1.0-0 to import.
	@if ! ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0'; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    echo "installing libusb-1.0-0 (needed by pyrealsense2)"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libusb-1.0-0 >/dev/null; \
	  else \
	    echo "warning: libusb-1.0-0 is missing and I am not root: 'sudo apt-get install libusb-1.0-0' for pyrealsense2"; \
	  fi; \
	fi
	@# The operator page's tests drive Debian's chromium (Playwright with the system browser).
	@if ! command -v chromium >/dev/null; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    echo "installing chromium (the operator page's browser tests)"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver >/dev/null; \
	  else \
	    echo "warning: chromium is missing and I am not root: 'sudo apt-get install chromium' for tests/test_view_page.py"; \
	  fi; \
	fi
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check -e '.[dev]'
	@touch $(STAMP)

# Two workers (pytest-xdist): most of the suite's time is real processes starting and waiting on
# each other, which overlaps. A file stays on one worker (--dist loadfile), so a module's fixture
# (a whole simulated run, a wheel build) is made once. Every test has a free port and a key prefix
# of its own, so two at once do not meet.
test: $(STAMP)
	$(PY) -m pytest -q -n 2 --dist loadfile --durations=15

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

# BT.CPP conformance: the corpus, BTCPP_DIFF_TREES random trees against BT.CPP itself
# (behaviortreepy), seeds from BTCPP_DIFF_SEED (CI runs 100 of them), and every real-world tree
# of tests/conformance/realworld (CI runs a sample of them).
conformance: $(STAMP)
	BTCPP_DIFF_TREES=$${BTCPP_DIFF_TREES:-1000} BTCPP_REALWORLD_TREES=all \
	  $(PY) -m pytest -q -s tests/test_btcpp_conformance.py tests/test_btcpp_realworld.py

# The whole fault suite (CI runs a bounded sample of it with `make test`).
faults: $(STAMP)
	SPOTTER_FAULTS=full $(PY) -m pytest -q tests/faults

# Property-based fuzzing of every agent request with many more examples than CI runs
# (hypothesis profile "fuzz": 2000 per parser test, 500 requests to a real agent).
fuzz: $(STAMP)
	HYPOTHESIS_PROFILE=fuzz $(PY) -m pytest -q tests/bad_inputs/test_wire_fuzz.py --hypothesis-show-statistics

# Seed 201 places the objects so that the first views are hidden (the carton, the bottle's glare):
# the sweep rejects five views on screen (D 1.7 to 6.6e3 cm^-4) and accepts the sixth (1.9e5 against
# the site's 6.99e4 cm^-4). In some seeds the first view already passes and the screen says so
# (README, "The method in the demo").
demo: $(STAMP)
	$(VENV)/bin/spotter run trees/cooperative_pick_place.xml --sim --seed 201

# The paper's task with both robots as simulated ROS 2 robots (Nav2, ros2_control,
# realsense2_camera over the --sim world), no Spotter agent: rmw_zenoh mode, then bridge mode.
demo-ros2: $(STAMP)
	$(VENV)/bin/spotter run trees/cooperative_pick_place.xml --sim --site sites/sim_lab_ros2.yaml
	$(VENV)/bin/spotter run trees/cooperative_pick_place.xml --sim --site sites/sim_lab_ros2_bridge.yaml

# A whole simulated run on the ROS 2 robots, interrupted during a base move (about 2 minutes).
ros2-sim-test: $(STAMP)
	SPOTTER_ROS2_SIM=1 $(PY) -m pytest -q tests/test_ros2_sim_run.py

clean:
	rm -rf $(VENV) runs .pytest_cache
