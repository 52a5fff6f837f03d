# sb3-magail: every target sets up .venv itself (idempotently) before it runs.
#   make demo           set up and run the main job
#   make test           set up and run the test suite (it includes the release check and the docs build)
#   make bench          set up and run the benchmarks (long; writes docs/)
#   make lint           ruff check + format check
#   make dist           build the sdist and the wheel into dist/ (python -m build)
#   make release-check  build, install the wheel into a fresh virtualenv outside the checkout, smoke-test it
#   make docs           the API reference (Sphinx, warnings are errors) into docs/api/_build/html
#   make zoo-configs    copy the top-level zoo_configs/*.yml (the source of truth) into the package
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip --disable-pip-version-check -q
# install torch first, from the pinned CPU wheel: an unpinned torch pulls a multi-GB CUDA build
TORCH_SPEC ?= torch==2.13.0
# imitation 1.0.1 pins stable-baselines3~=2.2.1 and gymnasium~=0.29; its real runtime needs come from the
# `baselines` extra and imitation itself goes in without its (stale) dependency pins
IMITATION_SPEC ?= imitation==1.0.1
# every extra the test suite exercises (tests/test_packaging.py checks each one exists in setup.cfg)
TEST_EXTRAS ?= dev,sisl,baselines,zoo,ray,notebooks,docs
PYTEST_ARGS ?= -n 2
DEMO_ARGS ?=
export TORCH_SPEC

.PHONY: demo test bench lint setup dist release-check docs clean-venv zoo-configs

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
	$(PIP) install -e ".[$(TEST_EXTRAS)]"
	$(PIP) install --no-deps "$(IMITATION_SPEC)"
	touch $@

setup: $(VENV)/.full

demo: $(VENV)/.core
	$(VENV)/bin/sb3-magail demo $(DEMO_ARGS)

test: $(VENV)/.full
	$(PY) -m pytest -q $(PYTEST_ARGS)

bench: $(VENV)/.full
	$(PY) benchmarks/run_all.py

lint: $(VENV)/.full
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

dist: $(VENV)/.full
	rm -rf dist
	$(PY) -m build --outdir dist .

release-check: $(VENV)/.full
	$(PY) -m pytest -q tests/test_release.py

docs: $(VENV)/.full
	$(PY) -m sphinx -W --keep-going -q -b html docs/api docs/api/_build/html
	@echo "API reference: docs/api/_build/html/index.html"

clean-venv:
	rm -rf $(VENV)

# zoo_configs/*.yml is what people edit; the package ships a copy (sb3_magail/zoo_configs/) so that an installed
# wheel finds it. tests/test_packaging.py fails while the two differ (zoo_configs/README.md). Needs no venv.
zoo-configs:
	rm -f sb3_magail/zoo_configs/*.yml
	cp zoo_configs/*.yml sb3_magail/zoo_configs/
