# Two commands for a fresh clone (see README):  make demo   |   make test
# Each creates or reuses the local virtual environment .venv by itself.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.satsplat-installed
# the demo needs the core only (no bpy, no pytest): a first `make demo` installs less
CORE   := $(VENV)/.satsplat-core
# Elsewhere than this machine, a CPU torch needs e.g. TORCH_PIP_ARGS="--index-url https://download.pytorch.org/whl/cpu"
TORCH_PIP_ARGS ?=
OUT    ?= out/demo
# torch on 2 shared cores: busy-waiting OpenMP threads make 2-thread runs 5-20x slower under load.
export OMP_WAIT_POLICY ?= PASSIVE
# --no-compile: no .pyc for the ~20,000 files of torch and its neighbours at install (about half
# the install's time); Python compiles the few modules it imports on first use.
PIP    := $(BIN)/python -m pip install -q --no-compile

.PHONY: demo test test-reference bench clean-venv train-env

demo: $(CORE)
	$(BIN)/satsplat demo --out $(OUT)

test: $(STAMP)
	$(BIN)/python -m pytest

# The tests against reference libraries (WBF vs ensemble-boxes, P/R vs ultralytics), which skip in
# `make test`; here a skip fails. .ci/run calls it after `make test`. ~40 MB in .venv-ref.
REF := $(VENV)-ref
test-reference: $(STAMP) $(REF)/.satsplat-installed
	SATSPLAT_REQUIRE_REFERENCE=1 PYTHONPATH=$(REF) $(BIN)/python -m pytest -m reference

$(REF)/.satsplat-installed: constraints/reference.txt
	$(BIN)/python -m pip install -q --no-deps --upgrade --target $(REF) -r constraints/reference.txt
	touch $@

$(CORE): pyproject.toml constraints/core.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(PIP) -c constraints/core.txt $(TORCH_PIP_ARGS) torch==2.13.0
	$(PIP) -c constraints/core.txt -e .
	touch $(CORE)

# the tests also need pytest and the bpy module (synthetic scenes, the operators)
$(STAMP): $(CORE)
	$(PIP) -c constraints/core.txt -e '.[dev,blender]'
	touch $(STAMP)

# Optional: detector training (ultralytics + torch 2.14.1 + torchvision 0.29.1, ~5.5 GB) in .venv-train
train-env: $(VENV)-train/.satsplat-installed
$(VENV)-train/.satsplat-installed: pyproject.toml constraints/train.txt
	test -x $(VENV)-train/bin/python || $(PYTHON) -m venv $(VENV)-train
	$(VENV)-train/bin/python -m pip install -q -c constraints/train.txt torch==2.14.1 torchvision==0.29.1
	$(VENV)-train/bin/python -m pip install -q -c constraints/train.txt -e '.[train,dev,blender]'
	touch $@

clean-venv:
	rm -rf $(VENV) $(VENV)-train $(VENV)-ref
