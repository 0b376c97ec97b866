# The two commands of the README, `make repro` and `make test`, each bootstrap .venv.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
KERNEL := otofrl
STAMP  := $(VENV)/.installed
SPEC   := $(VENV)/share/jupyter/kernels/$(KERNEL)/kernel.json
export PATH := $(abspath $(VENV))/bin:$(PATH)
export MPLBACKEND := Agg

.PHONY: setup repro test smoke lab bench

$(STAMP): requirements.txt requirements-d3rlpy.txt pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements.txt
	$(PY) -m pip install --quiet --no-deps -r requirements-d3rlpy.txt
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $(STAMP)

$(SPEC): $(STAMP)
	$(PY) -m ipykernel install --sys-prefix --name $(KERNEL) --display-name "Python (otofrl .venv)"

setup: $(SPEC)

# Rebuild every table and figure at paper scale (params.yaml).
repro: setup
	dvc repro

# Lint and format checks (ruff, pyproject.toml), unit tests, then every notebook at its small default
# parameters. The notebooks' scratch outputs go first: their checkpoints would let a rerun resume
# instead of training.
test: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(PY) -m pytest -q tests
	rm -rf data/nb-scratch
	$(PY) -m pytest -q --nbval-lax --nbval-kernel-name $(KERNEL) notebooks

# The pipeline at tiny scale: each notebook with its own small defaults.
smoke: setup
	rm -rf data/nb-scratch
	mkdir -p data/smoke
	for nb in notebooks/[0-9]*.ipynb; do \
	  papermill --kernel $(KERNEL) "$$nb" "data/smoke/$$(basename $$nb)" || exit 1; \
	done

lab: setup
	jupyter lab --notebook-dir=notebooks

bench: setup
	for name in sim train baselines online; do $(PY) -m otofrl_lib.bench $$name || exit 1; done
