# stereotrack — set-up, test, demo. Every target creates .venv on first use.
PY      ?= python3
VENV    ?= .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed-dev
NB_STAMP := $(VENV)/.installed-notebooks
TORCH_STAMP := $(VENV)/.installed-torch-cpu
# torch's CPU build (a local wheel where the machine has one), never a CUDA build: pinned as pyproject's `gpu` extra
TORCH_CPU := $(or $(firstword $(wildcard /opt/wheels/torch-2.13.0+cpu-*.whl)),torch==2.13.0 --index-url https://download.pytorch.org/whl/cpu)
DEMO_OUT ?= demo_out

.PHONY: demo test test-all bench lint install clean browser notebooks

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip setuptools wheel

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

$(NB_STAMP): pyproject.toml $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[dev,notebooks]'
	touch $(NB_STAMP)

install: $(STAMP)

# The torch path's equivalence tests (tests/tracking/test_gpu_background.py) run on the CPU build of torch and kornia.
# Best effort, tried once: without them those tests skip and say why.
$(TORCH_STAMP): $(STAMP)
	@$(BIN)/python -m pip install --quiet $(TORCH_CPU) && $(BIN)/python -m pip install --quiet 'kornia>=0.7' || \
	  echo "note: torch (CPU) / kornia not installed; the torch path's tests will be skipped"
	@touch $(TORCH_STAMP)

# Headless Chromium and its driver for the report and marking-page tests: Debian's packages, installed when
# absent and we may (root + apt).
browser:
	@{ command -v chromium && command -v chromedriver; } >/dev/null 2>&1 || { [ "$$(id -u)" = 0 ] && \
	  command -v apt-get >/dev/null 2>&1 && (apt-get update -qq && DEBIAN_FRONTEND=noninteractive \
	  apt-get install -y -qq chromium chromium-driver >/dev/null) ; } || \
	  echo "note: chromium / chromium-driver not installed; the browser tests will be skipped"

test: $(STAMP) $(TORCH_STAMP) browser
	$(BIN)/python -m pytest -m "not slow"

# the slow suite executes the notebooks with nbclient: it installs the `notebooks` extra
test-all: $(NB_STAMP) $(TORCH_STAMP) browser
	$(BIN)/python -m pytest

demo: $(STAMP)
	$(BIN)/stereotrack demo --out $(DEMO_OUT)

bench: $(STAMP)
	$(BIN)/python -m benchmarks

# Execute the notebooks with nbclient and store them with their outputs (the `notebooks` extra).
notebooks: $(NB_STAMP)
	$(BIN)/python notebooks/execute.py

lint: $(STAMP)
	$(BIN)/ruff check photogrammetry tracking georef tests benchmarks

clean:
	rm -rf $(VENV) build *.egg-info $(DEMO_OUT)
