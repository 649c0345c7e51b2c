# Two commands do everything on a fresh machine (see README):
#   make paper   reproduce the paper's section 4 into results/paper
#   make test    lint and run the test suite
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: install paper test lint bench clean clean-cache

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

clean: clean-cache
	rm -rf $(VENV) results .pytest_cache

# numba invalidates a cached kernel only when its own file changes, not a helper it
# inlines from another module (README, Layout): after editing one, drop the caches.
clean-cache:
	find auv_gym -name '*.nbi' -delete -o -name '*.nbc' -delete
