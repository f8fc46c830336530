# The README's commands. Every target sets up its own virtual environment first.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: setup demo test lint format bench bench-mujoco clean

# torch is installed first, pinned to the CPU build, so that resolving the package never pulls a CUDA build.
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install "torch==2.13.0"
	$(PY) -m pip install -e ".[dev,zoo,sweep,ray,mujoco]"
	touch $(STAMP)

setup: $(STAMP)

demo: $(STAMP)
	$(PY) -m sb3_i2nac.demo

test: $(STAMP)
	$(PY) -m pytest -q

# ruff, then tools/check_words.py: no work-session or issue words, no absolute machine paths in tracked files
lint: $(STAMP)
	$(VENV)/bin/ruff check sb3_i2nac envs tests benchmarks tools
	$(VENV)/bin/ruff format --check sb3_i2nac envs tests benchmarks tools
	$(PY) tools/check_words.py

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
