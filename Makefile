# Two entry points for a fresh machine: `make demo` (main job) and `make test`.
# Each creates the virtual environment and installs everything it needs first.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
PIP_FLAGS ?= -q

.PHONY: demo test bench venv colcon-check clean

venv: $(STAMP)

$(STAMP): setup.py setup.cfg constraints-ci.txt
	python3 -m venv $(VENV)
	$(PY) -m pip install $(PIP_FLAGS) -c constraints-ci.txt -e '.[ros,test]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/uav-ls-rl demo

test: $(STAMP)
	$(VENV)/bin/python -m pytest -q

bench: $(STAMP)
	$(PY) -m pip install $(PIP_FLAGS) -c constraints-ci.txt -e '.[ros,test,bench]'
	$(PY) bench/run_all.py

clean:
	rm -rf $(VENV) build install log *.egg-info
