# Eye Servo — developer commands. `make test` and `make demo` work on a fresh machine:
# the first run creates $(VENV) with Python 3.11 and the pinned packages.
PYTHON ?= python3.11
BPY ?= 5.0.1
VENV ?= .venv
PY := $(VENV)/bin/python

.PHONY: test bench venv clean

venv: $(VENV)/.ready

$(VENV)/.ready: requirements.txt Makefile
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -q --disable-pip-version-check bpy==$(BPY) -r requirements.txt
	touch $@

test: $(VENV)/.ready
	$(PY) -m pytest

bench: $(VENV)/.ready
	$(PY) bench/core.py

clean:
	rm -rf dist out .pytest_cache
