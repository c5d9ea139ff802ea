# Two commands do all the set-up on a fresh machine: `make demo` and `make test`.
# Both create .venv and install everything (apt packages for headless EGL rendering included).
SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: venv demo test lint bench clean

$(VENV)/.installed: pyproject.toml scripts/setup.sh
	bash scripts/setup.sh
	touch $@

venv: $(VENV)/.installed

demo: venv
	$(PY) -m envs.demo --out runs/demo

test: venv
	$(PY) -m pytest -x -p no:cacheprovider

lint: venv
	$(VENV)/bin/ruff check .

clean:
	rm -rf $(VENV) runs
