# Every target creates .venv on first use and installs agrl into it.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
LAUNCHERS_STAMP := $(VENV)/.installed-launchers
export MUJOCO_GL ?= egl

.PHONY: install test test-slow test-launchers run bench lint

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -c "import torch" 2>/dev/null || $(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -q

test-slow: $(STAMP)
	$(PY) -m pytest -q -m slow

# The recipes through submitit's local executor, a Ray head of their own and joblib (the
# extras slurm and ray installed first): tests/agrl/test_launchers.py, a few minutes.
$(LAUNCHERS_STAMP): $(STAMP)
	$(PY) -m pip install --quiet -e ".[dev,slurm,ray]"
	touch $(LAUNCHERS_STAMP)

test-launchers: $(LAUNCHERS_STAMP)
	$(PY) -m pytest -q -m launchers tests/agrl/test_launchers.py

run: $(STAMP)
	$(VENV)/bin/agrl run experiment=direct_distill

# The CPU benchmarks; bench/launchers.py needs the extras (make test-launchers installs them),
# bench/gpu.py a CUDA device, bench/levers.py 20 minutes of training, bench/critic_greedy.py and
# bench/frozen_critic.py a trained run's directory: run those by hand.
BY_HAND := bench/launchers.py bench/gpu.py bench/levers.py bench/critic_greedy.py \
	bench/frozen_critic.py
CPU_BENCHES := $(filter-out $(BY_HAND),$(wildcard bench/*.py))

bench: $(STAMP)
	for f in $(CPU_BENCHES); do echo "== $$f"; $(PY) $$f || exit 1; done

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
