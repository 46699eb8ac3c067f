# philc: the two commands of the README's Quickstart.
#   make run   - set up .venv, install philc, run the main job
#   make test  - set up .venv, install philc with its test extras, run the tests
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin

.PHONY: run test bench lint clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade pip

$(VENV)/.stamp-run: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -e .
	touch $@

$(VENV)/.stamp-test: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -e '.[test]'
	touch $@

run: $(VENV)/.stamp-run
	$(BIN)/philc reproduce all --out results --force

# The browser tests drive Debian's chromium; installed here when missing (needs root and apt).
$(VENV)/.stamp-browser: | $(BIN)/python
	@if command -v chromium >/dev/null && command -v chromedriver >/dev/null; then :; \
	elif command -v apt-get >/dev/null && [ "$$(id -u)" = 0 ]; then \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
	    chromium chromium-driver >/dev/null; \
	else echo "make: no chromium and no root apt-get: the browser tests will be skipped"; fi
	touch $@

test: $(VENV)/.stamp-test $(VENV)/.stamp-browser
	$(BIN)/python -m pytest -q -n 2

bench: $(VENV)/.stamp-test
	$(BIN)/python -m pip install -q -e '.[bench]'
	$(BIN)/python benchmarks/bench_simulate.py
	$(BIN)/python benchmarks/bench_batch.py
	$(BIN)/python benchmarks/bench_noilc.py
	$(BIN)/python benchmarks/bench_mujoco.py

lint: $(VENV)/.stamp-test
	$(BIN)/python -m pip install -q 'ruff>=0.5'
	$(BIN)/python -m ruff check src tests benchmarks examples

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis
