# The two commands of the README:
#   make demo   the paper's shot: fracture, explode, dodge, evaluate, render (see README)
#   make test   lint and the test suite (BLENDER=4.2 for the minimum supported version)
# Both set up what they need on a fresh machine (scripts/bootstrap.sh) and are idempotent.

BLENDER ?= 5.0
VENV := $(if $(filter 5.0,$(BLENDER)),.venv,.venv-$(BLENDER))
PY := $(VENV)/bin/python
PYTEST_ARGS ?=

.PHONY: demo test lint format build bench clean setup

setup:
	@bash scripts/bootstrap.sh $(BLENDER) >/dev/null

demo: setup
	$(PY) scripts/demo.py

lint: setup
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .

test: lint
	$(PY) -m pytest $(PYTEST_ARGS)

format: setup
	$(PY) -m ruff format .
	$(PY) -m ruff check --fix .

build: setup
	$(PY) scripts/build_extension.py

bench: setup
	$(PY) scripts/bench_core.py
	$(PY) scripts/bench_fracture.py

clean:
	rm -rf dist build .pytest_cache
