# The developer interface: CI runs exactly these targets.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip
# The one torch pin: torch with the torchvision it imports beside (the CNN map similarity,
# `experiment --cnn-similarity`, and its tests); ~5.6 GB. `make setup LIGHT=1` installs the CPU wheel
# torch==2.13.0 alone (~750 MB) and leaves the similarity out (its tests skip, saying so).
ifdef LIGHT
EXTRAS := dev,viz,slam,rl,ray,bag
TORCH_PIN := torch==2.13.0
else
EXTRAS := dev,viz,slam,rl,ray,bag,similarity
TORCH_PIN := torch==2.14.1 torchvision==0.29.1
endif
export NUMBA_CACHE_DIR ?= $(CURDIR)/.numba-cache

.PHONY: setup demo test test-fast check lint typecheck bench bench-full clean

$(VENV)/.installed: pyproject.toml
	@echo "== explorl setup in $(VENV): torch ($(TORCH_PIN)), then explorl with [$(EXTRAS)]"
	@echo "   (gtsam for SLAM, numba, gymnasium + sb3-contrib, ray, matplotlib); ~3 min on 2 cores"
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet --upgrade pip
	@echo "== 1/2 torch first, the pinned CPU build, so nothing later pulls a CUDA one"
	$(PIP) install --progress-bar on $(TORCH_PIN)
	@echo "== 2/2 explorl and its extras"
	$(PIP) install --progress-bar on -e ".[$(EXTRAS)]"
	$(PY) -c "import explorl, gtsam, numba" && touch $@
	@echo "== setup done: .venv/bin/explorl --help"

setup: $(VENV)/.installed

demo: setup
	$(VENV)/bin/explorl demo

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
