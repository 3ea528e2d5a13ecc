# Two entry points a new user needs: `make demo` (the main job) and `make test`.
# Both create the virtualenv on first use. torch is pinned to the CPU wheel that is
# installed before the package, so pip never pulls a multi-GB CUDA build.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
OUT    ?= runs/demo

.PHONY: demo test test-slow lint typecheck bench venv clean lock dist

venv: $(STAMP)

# Every dependency comes from the lock, pinned with hashes: MuJoCo's version changes the
# data set, so every documented number is from exactly this install.
$(STAMP): pyproject.toml requirements.lock
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --require-hashes -r requirements.lock
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $(STAMP)

# Regenerate the lock from pyproject.toml's ranges and lock-constraints.txt. A deliberate
# step: rerun the documented measurements afterwards, or say which numbers changed.
# The CPU torch wheel is looked up in TORCH_WHEELS (a folder or an index URL).
TORCH_WHEELS ?= /opt/wheels
lock: $(STAMP)
	$(BIN)/pip-compile --quiet --generate-hashes --allow-unsafe --extra dev --strip-extras \
		-c lock-constraints.txt --find-links $(TORCH_WHEELS) --no-emit-find-links --no-emit-index-url \
		-o requirements.lock pyproject.toml

demo: $(STAMP)
	$(BIN)/latentim demo --out $(OUT) -j 2

test: $(STAMP)
	$(BIN)/python -m pytest -q

test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -m slow

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/lint-imports --no-cache
	$(BIN)/ruff format --check src tests benchmarks

typecheck: $(STAMP)
	$(BIN)/mypy

bench: $(STAMP)
	$(BIN)/python -m benchmarks $(BENCH)

# The sdist and the wheel in dist/, checked by twine (metadata, README rendering). Built
# without isolation, with the lock's setuptools: nothing is downloaded.
dist: $(STAMP)
	rm -rf dist build
	$(BIN)/python -m build --no-isolation --outdir dist .
	$(BIN)/twine check --strict dist/*

clean:
	rm -rf $(VENV) dist build .pytest_cache .mypy_cache .ruff_cache
