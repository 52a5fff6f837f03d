# sb3-magail: every target sets up .venv itself (idempotently) before it runs.
#   make demo   set up and run the main job
#   make test   set up and run the test suite
#   make bench  set up and run the benchmarks (long; writes docs/)
#   make lint   ruff check + format check
#   make zoo-configs  copy the top-level zoo_configs/*.yml (the source of truth) into the package
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip --disable-pip-version-check -q
# install torch first, from the pinned CPU wheel: an unpinned torch pulls a multi-GB CUDA build
TORCH_SPEC ?= torch==2.13.0
# imitation 1.0.1 pins stable-baselines3~=2.2.1 and gymnasium~=0.29; its real runtime needs come from the
# `baselines` extra and imitation itself goes in without its (stale) dependency pins
IMITATION_SPEC ?= imitation==1.0.1
DEMO_ARGS ?=

.PHONY: demo test bench lint setup clean-venv zoo-configs

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --upgrade pip setuptools wheel

$(VENV)/.torch: | $(PY)
	$(PIP) install "$(TORCH_SPEC)"
	touch $@

$(VENV)/.core: setup.cfg pyproject.toml $(VENV)/.torch
	$(PIP) install -e .
	touch $@

$(VENV)/.full: setup.cfg pyproject.toml $(VENV)/.torch
	$(PIP) install -e ".[dev,sisl,baselines,zoo,notebooks,ray]"
	$(PIP) install --no-deps "$(IMITATION_SPEC)"
	touch $@

setup: $(VENV)/.full

demo: $(VENV)/.core
	$(VENV)/bin/sb3-magail demo $(DEMO_ARGS)

test: $(VENV)/.full
	$(PY) -m pytest -q

bench: $(VENV)/.full
	$(PY) benchmarks/run_all.py

lint: $(VENV)/.full
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

clean-venv:
	rm -rf $(VENV)

# zoo_configs/*.yml is what people edit; the package ships a copy (sb3_magail/zoo_configs/) so that an installed
# wheel finds it. tests/test_packaging.py fails while the two differ (zoo_configs/README.md). Needs no venv.
zoo-configs:
	rm -f sb3_magail/zoo_configs/*.yml
	cp zoo_configs/*.yml sb3_magail/zoo_configs/
