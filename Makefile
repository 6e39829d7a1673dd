# Quick start: `make demo` (the main job) and `make test` (the whole suite).
# Each creates .venv and installs what it needs on first use.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
PIP    := $(BIN)/python -m pip --disable-pip-version-check

.PHONY: demo test reproduce benchmark lint clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --upgrade pip

# The demo needs the package, the render extra (pygame, Pillow for GIFs) and the
# train extra for the shipped agents (torch from its CPU build).
$(VENV)/.demo: pyproject.toml | $(BIN)/python
	$(PIP) install torch==2.13.0
	$(PIP) install -e ".[render,train]"
	touch $@

# The tests also need the train, lab and dev extras (stable-baselines3; torch from its CPU build,
# which `pip install torch==2.13.0` takes from the machine's local index) and dev.
$(VENV)/.test: pyproject.toml | $(BIN)/python
	$(PIP) install torch==2.13.0
	$(PIP) install -e ".[train,render,lab,docs,dev]"
	touch $@ $(VENV)/.demo

demo: $(VENV)/.demo
	$(BIN)/python -m pendubot_gym.evaluate --all

# The tests run on every core (pytest-xdist, a worker per core, torch on one thread
# in each): the suite is many independent minutes-long tests.
test: $(VENV)/.test
	$(BIN)/ruff check .
	NO_MKDOCS_2_WARNING=1 $(BIN)/python -m mkdocs build --strict --quiet --site-dir .site
	SDL_VIDEODRIVER=dummy OMP_NUM_THREADS=1 $(BIN)/python -m pytest -q -ra -n auto --dist worksteal

reproduce: $(VENV)/.demo
	$(BIN)/python -m pendubot_gym.reproduce

benchmark: $(VENV)/.demo
	$(BIN)/python benchmarks/step_throughput.py
	OMP_NUM_THREADS=1 $(BIN)/python benchmarks/train_throughput.py
	OMP_NUM_THREADS=1 $(BIN)/python benchmarks/vector_throughput.py

lint: $(VENV)/.test
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) runs .pytest_cache .site
