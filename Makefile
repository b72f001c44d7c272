# pilotid: `make demo` runs the main job end to end, `make test` runs lint and the tests.
# Both create .venv and install everything on first use (Python 3.11 and make suffice).

PYTHON ?= $(shell command -v python3.11 2>/dev/null || command -v python3)
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.pilotid-installed
# The CPU build of torch lies on this machine's disk; pinning it first keeps pip from
# fetching a multi-GB CUDA build when stable-baselines3 asks for torch.
TORCH  := torch==2.13.0
DEMO_OUT ?= reports/demo
PYTEST_ARGS ?= -n 2
# One BLAS thread per process: the test workers and the benchmarks' baselines then share
# the machine's cores predictably instead of oversubscribing them.
export OPENBLAS_NUM_THREADS ?= 1
export OMP_NUM_THREADS ?= 1

.PHONY: install demo test lint unit bench clean

install: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet $(TORCH)
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	@touch $(STAMP)

demo: install
	$(BIN)/pilotid modes
	$(BIN)/pilotid demo --out $(DEMO_OUT)

test: install lint unit

lint: install
	$(BIN)/ruff check .

unit: install
	$(BIN)/python -m pytest $(PYTEST_ARGS) --nbmake tests notebooks

bench: install
	$(BIN)/python benchmarks/env_throughput.py
	$(BIN)/python benchmarks/identify_speed.py
	$(BIN)/python benchmarks/identification_accuracy.py
	$(BIN)/python benchmarks/identification_limits.py
	$(BIN)/python benchmarks/rl_training.py
	$(BIN)/python benchmarks/campaign_scaling.py

clean:
	rm -rf $(VENV) build dist *.egg-info .pytest_cache .ruff_cache reports
