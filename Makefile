# The developer interface: CI runs exactly these targets.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip
EXTRAS := dev,viz,slam,rl,ray,similarity
# torch with the torchvision it imports beside (the CNN map similarity runs in the tests); both lie on
# these machines' disk (~5.6 GB, ~90 s). Without torchvision, torch==2.13.0 (the CPU wheel) is enough.
TORCH_PIN := torch==2.14.1 torchvision==0.29.1
export NUMBA_CACHE_DIR ?= $(CURDIR)/.numba-cache

.PHONY: setup demo test test-fast check lint typecheck bench bench-full clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet --upgrade pip
	# torch first, from the pinned CPU wheel, so nothing later pulls a CUDA build
	$(PIP) install --quiet $(TORCH_PIN)
	$(PIP) install --quiet -e ".[$(EXTRAS)]"
	touch $@

setup: $(VENV)/.installed

demo: setup
	$(VENV)/bin/explorl reproduce --quick

test: setup
	$(PY) -m pytest -q

test-fast: setup
	$(PY) -m pytest -q -m "not slow"

lint: setup
	$(VENV)/bin/ruff check src tests
	$(VENV)/bin/ruff format --check src tests

typecheck: setup
	$(VENV)/bin/mypy

check: lint typecheck test

bench: setup
	$(VENV)/bin/explorl bench sensors
	$(VENV)/bin/explorl bench slam
	$(VENV)/bin/explorl bench explore --seeds 0-4

bench-full: setup
	$(VENV)/bin/explorl bench explore --seeds 0-19

clean:
	rm -rf $(VENV) .numba-cache .pytest_cache .mypy_cache .ruff_cache explorl-runs
