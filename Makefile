# Two commands do all the set-up on a fresh machine: `make demo` and `make test`.
# Both create .venv and install everything (apt packages for headless EGL rendering included).
SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: venv demo standing test lint sizes clean

$(VENV)/.installed: pyproject.toml scripts/setup.sh scripts/constraints.txt
	bash scripts/setup.sh
	touch $@

venv: $(VENV)/.installed

# The main job: the scripted pipeline carries the table on paper_1; plots, metrics and the demo video
# (a camera following the pair, the head cameras, the top-down map with the plan and the mapped grid).
demo: venv
	$(PY) -m evaluation.evaluate --maps paper_1 --video --out runs/demo

# The standing pair for 10 s (MP4 + PNG): the simulation alone.
standing: venv
	$(PY) -m envs.demo --out runs/standing

# The test suite, after the size and layering table (scripts/check_sizes.py; --strict would fail on it).
test: venv
	$(PY) scripts/check_sizes.py
	$(PY) -m pytest -x -p no:cacheprovider

lint: venv
	$(VENV)/bin/ruff check .

# Fails while a module, an import cycle or a function breaks the limits that scripts/check_sizes.py prints.
sizes: venv
	$(PY) scripts/check_sizes.py --strict

clean:
	rm -rf $(VENV) runs
