# Bootstrap: a local virtual environment installed from pyproject.toml.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# Test workers: one per core. (The suite keeps both cores busy, 96 % over
# a whole run sampled from /proc/stat on 2026-12-24, so more workers cannot
# make it faster; and with more workers than cores a starved robot process
# can miss its Zenoh lease, 1 s, and drop out of its run.)
WORKERS ?= auto
# (--durations: the slowest tests at the end of every run, CI's included,
# where the suite's time goes)

.PHONY: demo test venv clean

demo: $(STAMP)
	$(BIN)/ridgelink demo

test: $(STAMP)
	$(BIN)/python -m pytest -q -n $(WORKERS) --dist worksteal --durations=25 $(PYTEST_ARGS)

venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test]'
	touch $(STAMP)

clean:
	rm -rf $(VENV) build *.egg-info
