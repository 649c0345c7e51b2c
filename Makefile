# Two commands do everything on a fresh machine (see README):
#   make paper   reproduce the paper's section 4 into results/paper
#   make test    lint and run the test suite
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: install paper test lint bench clean

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt -e '.[rl,dev,clients,screenshots,stonesoup,mpc,ray]'
	touch $(STAMP)

install: $(STAMP)

paper: $(STAMP)
	$(VENV)/bin/auv-gym paper --out results/paper

lint: $(STAMP)
	$(VENV)/bin/ruff check .

test: $(STAMP) lint
	$(PY) -m pytest -q --durations=25

bench: $(STAMP)
	$(PY) scripts/bench_sde.py

clean:
	rm -rf $(VENV) results .pytest_cache
