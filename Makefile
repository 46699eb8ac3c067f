# philc: the two commands of the README's Quickstart.
#   make run   - set up .venv, install philc, run the main job
#   make test  - set up .venv, install philc with its test extras, run the tests
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin

.PHONY: run test test-lowest test-slow bench lint docs wheel-check clean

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

# The browser tests drive Debian's chromium, and the site uses Debian's MathJax offline;
# installed here when missing (needs root and apt).
$(VENV)/.stamp-browser: | $(BIN)/python
	@if command -v chromium >/dev/null && command -v chromedriver >/dev/null \
	  && [ -f /usr/share/javascript/mathjax/MathJax.js ]; then :; \
	elif command -v apt-get >/dev/null && [ "$$(id -u)" = 0 ]; then \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
	    chromium chromium-driver libjs-mathjax >/dev/null; \
	else echo "make: no chromium and no root apt-get: the browser tests will be skipped"; fi
	touch $@

test: $(VENV)/.stamp-test $(VENV)/.stamp-browser
	$(BIN)/python -m pytest -q -n 2 --dist worksteal -m "not slow"

# CI's second job: the same tests with every direct dependency at the lowest release
# pyproject.toml allows (uv's lowest-direct resolution; what those pull in at its newest).
LOWEST := .venv-lowest
$(LOWEST)/.stamp: pyproject.toml .ci/lowest_requirements.py
	rm -rf $(LOWEST)
	$(PYTHON) -m venv $(LOWEST)
	$(LOWEST)/bin/python -m pip install -q 'uv>=0.4'
	$(LOWEST)/bin/python .ci/lowest_requirements.py test > $(LOWEST)/requirements.txt
	$(LOWEST)/bin/uv pip install -q --python $(LOWEST)/bin/python --resolution lowest-direct \
	  -r $(LOWEST)/requirements.txt
	$(LOWEST)/bin/uv pip install -q --python $(LOWEST)/bin/python --no-deps -e .
	touch $@

test-lowest: $(LOWEST)/.stamp $(VENV)/.stamp-browser
	$(LOWEST)/bin/python -m pip list 2>/dev/null | grep -iE '^(numpy|scipy|jax|jaxlib|mujoco|casadi|dask|xarray|matplotlib) '
	$(LOWEST)/bin/python -m pytest -q -n 2 --dist worksteal -m "not slow"

# The long multi-process tests (marked slow: SIGKILL and resume of every law, killed sweeps,
# live views in a browser, the 200-period reacher); CI runs them after `make test`.
test-slow: $(VENV)/.stamp-test $(VENV)/.stamp-browser
	$(BIN)/python -m pytest -q -n 2 --dist worksteal -m slow

bench: $(VENV)/.stamp-test
	$(BIN)/python -m pip install -q -e '.[bench]'
	$(BIN)/python benchmarks/bench_simulate.py
	$(BIN)/python benchmarks/bench_batch.py
	$(BIN)/python benchmarks/bench_noilc.py
	$(BIN)/python benchmarks/bench_mujoco.py
	$(BIN)/python benchmarks/bench_store.py
	$(BIN)/python benchmarks/bench_first_point.py

# Style (ruff) and types (mypy over src/, configured in pyproject.toml).
lint: $(VENV)/.stamp-test
	$(BIN)/python -m pip install -q 'ruff>=0.5' 'mypy>=1.11'
	$(BIN)/python -m ruff check src tests benchmarks examples
	$(BIN)/python -m ruff format --check src tests benchmarks examples
	$(BIN)/python -m mypy

# The documentation site, offline, warnings as errors, into docs/_build/html.
$(VENV)/.stamp-docs: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -e '.[docs]'
	touch $@

docs: $(VENV)/.stamp-docs $(VENV)/.stamp-browser
	rm -rf docs/generated docs/_build/html/.doctrees  # written afresh: no page or reference left from a moved name
	$(BIN)/python -m sphinx -W --keep-going -b html docs docs/_build/html

# The wheel as a user gets it: built, installed with its MuJoCo extra into a fresh virtual
# environment (dependencies from the index), then the paper's tracking problem and a robot
# written by `philc init` run from it, outside the source tree.
WHEEL_VENV := build/wheel-venv
wheel-check: | $(BIN)/python
	rm -rf dist $(WHEEL_VENV) build/wheel-run
	$(BIN)/python -m pip wheel --no-deps -q -w dist .
	$(PYTHON) -m venv $(WHEEL_VENV)
	$(WHEEL_VENV)/bin/python -m pip install -q "$$(ls dist/philc-*.whl)[mujoco]"
	mkdir -p build/wheel-run
	cd build/wheel-run && ../wheel-venv/bin/python -c "import philc, sys; \
	  assert 'wheel-venv' in philc.__file__, philc.__file__; print('philc', philc.__version__, philc.__file__)"
	cd build/wheel-run && ../wheel-venv/bin/philc reproduce tracking --periods 6 --out out --no-figures
	cd build/wheel-run && ../wheel-venv/bin/philc init paper-arm -o arm.toml
	cd build/wheel-run && ../wheel-venv/bin/philc run arm.toml --periods 6 --out arm --no-figures
	cd build/wheel-run && ../wheel-venv/bin/python -m philc status arm
	cd build/wheel-run && ../wheel-venv/bin/philc examples ex
	cd build/wheel-run && ../wheel-venv/bin/philc run ex/robots/paper_arm.toml --periods 4 --out robot --no-figures
	cd build/wheel-run && ../wheel-venv/bin/python -c "from philc.engine.sweep import SweepSpec; \
	  print(len(SweepSpec.from_toml('ex/robustness_quick.toml').points), 'sweep points')"

clean:
	rm -rf $(VENV) $(LOWEST) .pytest_cache .hypothesis
