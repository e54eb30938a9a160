# Two entry points for a fresh machine: `make demo` (main job) and `make test`.
# Each creates the virtual environment and installs everything it needs first.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
PIP_FLAGS ?= -q

.PHONY: demo test bench venv clean

venv: $(STAMP)

$(STAMP): setup.py setup.cfg constraints-ci.txt
	python3 -m venv $(VENV)
	$(PY) -m pip install $(PIP_FLAGS) -c constraints-ci.txt -e '.[ros,test,sweep]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/uav-ls-rl demo

test: $(STAMP)
	$(VENV)/bin/python -m pytest -q

# Benchmarks (not tests): minutes for the first three, tens of minutes for training.
bench: $(STAMP)
	$(PY) -m pip install $(PIP_FLAGS) -c constraints-ci.txt -e '.[ros,test,sweep,bench]'
	$(PY) bench/bench_core.py
	$(PY) bench/bench_ros.py --missions 5
	$(PY) bench/bench_mavlink.py
	if [ -n "$${UAV_LS_RL_SITL:-}" ]; then $(PY) bench/bench_sitl.py; fi
	$(PY) bench/bench_sb3.py --seconds 60
	$(PY) bench/bench_policy.py
	$(PY) bench/bench_train.py

clean:
	rm -rf $(VENV) build install log *.egg-info
