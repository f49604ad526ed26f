# Two commands do all the set-up on a fresh machine with Python 3.11:
#   make run    the main job (scout -> map -> risk -> plan -> rover mission), results + figures
#   make test   the test suite
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# BLAS on 2 cores: small linear algebra is faster single-threaded (see benchmarks/).
export OMP_NUM_THREADS ?= 1
export OPENBLAS_NUM_THREADS ?= 1
export MKL_NUM_THREADS ?= 1
export MPLBACKEND ?= Agg

.PHONY: install run test lint bench clean

install: $(STAMP)

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q -U pip setuptools wheel
	$(BIN)/pip install -q -e '.[all]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/lsrc mission --config configs/white_sands.yaml --out out/mission

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/pytest -n 2 -q

lint: $(STAMP)
	$(BIN)/ruff check .

bench: $(STAMP)
	$(BIN)/python benchmarks/gp_update.py
	$(BIN)/python benchmarks/risk_map.py

clean:
	rm -rf $(VENV) out .pytest_cache .ruff_cache
