# The README's commands. Every target sets up its own virtual environment first: `make demo` the package alone
# (BASE), the others with every extra (STAMP; `make setup`).
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
BASE := $(VENV)/.base
STAMP := $(VENV)/.installed
EXTRAS := dev,zoo,sweep,ray,mujoco
# torch is installed first, its CPU build on any machine, so that resolving the package never pulls a CUDA build
# (several GB): PyTorch's CPU wheel index as an extra index, where pip prefers its 2.13.0+cpu to PyPI's 2.13.0 (a
# CUDA build on Linux; macOS wheels are CPU builds either way). An extra index, not --index-url, so that a
# machine with its own package mirror or wheel folder still resolves; `make setup TORCH_INDEX=` leaves it out.
TORCH_VERSION ?= 2.13.0
TORCH_INDEX ?= https://download.pytorch.org/whl/cpu

.PHONY: setup demo test lint format bench bench-mujoco clean

$(BASE): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install $(if $(TORCH_INDEX),--extra-index-url $(TORCH_INDEX) )"torch==$(TORCH_VERSION)"
	$(PY) -m pip install -e .
	touch $(BASE)

$(STAMP): $(BASE)
	$(PY) -m pip install -e ".[$(EXTRAS)]"
	touch $(STAMP)

setup: $(STAMP)

demo: $(BASE)
	$(PY) -m sb3_i2nac.demo

test: $(STAMP)
	$(PY) -m pytest -q

# ruff, then tools/check_words.py: no work-session or issue words, no absolute machine paths in tracked files;
# tools/render_docs.py --check: every marked number in the docs is its expression's value over the results
lint: $(STAMP)
	$(VENV)/bin/ruff check sb3_i2nac envs tests benchmarks tools
	$(VENV)/bin/ruff format --check sb3_i2nac envs tests benchmarks tools
	$(PY) tools/check_words.py
	$(PY) tools/render_docs.py --check

format: $(STAMP)
	$(VENV)/bin/ruff format sb3_i2nac envs tests benchmarks tools
	$(VENV)/bin/ruff check --fix sb3_i2nac envs tests benchmarks tools

bench: $(STAMP)
	$(PY) benchmarks/speed.py
	$(PY) benchmarks/learning.py

# the continuous-control benchmark, reduced: one seed, 200k steps, InvertedPendulum-v5 and Hopper-v5, I2NAC and
# PPO (about 5 min on a 2-core machine); the full runs and their results: docs/benchmarks.md
bench-mujoco: $(STAMP)
	$(PY) benchmarks/continuous_control.py --quick --contenders i2nac ppo --out outputs/mujoco_quick

clean:
	rm -rf $(VENV) runs outputs .pytest_cache
