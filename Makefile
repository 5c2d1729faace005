# Two targets do all set-up on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV   ?= .venv
PY      = $(VENV)/bin/python
PIP     = $(PY) -m pip

.PHONY: demo test test-slow bench docs clean

$(VENV)/bin/python:
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet --upgrade pip

# demo installs coopsym alone: it runs the thesis's system only (example-robot-data's 414 MB of robot meshes, the
# [robots] extra, are for two_ur5.toml and `coopsym check example-robot-data:...`; `make test` installs them).
$(VENV)/.installed: pyproject.toml | $(VENV)/bin/python
	$(PIP) install --progress-bar off -e .  # not --quiet: its unpacking alone was 17 s of silence
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(VENV)/bin/python
	$(PIP) install --quiet -e '.[test]'
	touch $(VENV)/.installed $@

# Three steps, each told as it goes ("[k/n] stage: N of M done, ... about T left"; a line at least every 8 s).
demo: $(VENV)/.installed
	@echo "make demo: the audit, the closed chain and every experiment of the thesis -> reports/REPORT.md"
	@echo "(2 cores, fresh clone, cold cache: 4 min 24 s measured, install included; every stage prints its time left; a rerun reads reports/runs/)"
	$(VENV)/bin/coopsym audit thesis --out reports/
	$(PY) analysis/closed_chain.py --out reports/
	$(VENV)/bin/coopsym reproduce --out reports/ --best-fit reports/calibration.json
	@echo "done: reports/REPORT.md. To call coopsym from this shell: . $(VENV)/bin/activate (or run $(VENV)/bin/coopsym)"

test: $(VENV)/.installed-test
	$(PY) -m pytest

test-slow: $(VENV)/.installed-test
	$(PY) -m pytest -m slow

$(VENV)/.installed-docs: pyproject.toml | $(VENV)/bin/python
	$(PIP) install --quiet -e '.[docs]'
	touch $@

# The API reference and tutorial -> docs/_build/html/index.html; any warning fails the build.
docs: $(VENV)/.installed-docs
	$(PY) -m sphinx -W --keep-going -E -q -b html docs docs/_build/html
	@echo "wrote docs/_build/html/index.html"

bench: $(VENV)/.installed-test
	$(PY) benchmarks/derive.py
	$(PY) benchmarks/simulate.py
	$(PY) benchmarks/controllers.py
	$(PY) benchmarks/scaling.py
	$(PY) benchmarks/pinocchio_cpp.py --json
	$(PY) benchmarks/study.py
	$(PY) benchmarks/optimal_control.py
	$(PY) benchmarks/startup.py

clean:
	rm -rf $(VENV) build src/*.egg-info .pytest_cache docs/_build docs/_autosummary docs/gallery.rst
