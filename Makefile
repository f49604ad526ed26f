# Two commands do all the set-up on a fresh machine with Python 3.11:
#   make run    the main job (scout -> map -> risk -> plan -> rover mission), results + figures
#   make test   the test suite
#   make docs   the documentation site (docs/ -> site/)
# Each installs from the committed lock first: a new upstream release changes nothing here
# until `make lock` is run and its result committed.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
LOCK := requirements/lock.txt
STAMP := $(VENV)/.installed
# `make lock` keeps the versions already locked (running it again gives the same file) and
# adds what a new requirement needs; `make lock UPGRADE=1` re-resolves everything from the
# releases uploaded before this time (move it forward to take newer ones).
LOCK_UPLOADED_PRIOR_TO := 2026-12-18T00:00:00Z
UPGRADE ?=
# BLAS on 2 cores: small linear algebra is faster single-threaded (see benchmarks/).
export OMP_NUM_THREADS ?= 1
export OPENBLAS_NUM_THREADS ?= 1
export MKL_NUM_THREADS ?= 1
export MPLBACKEND ?= Agg
# `make bench QUICK=1`: the slow benchmarks in their short form (fewer repeats or seeds).
QUICK ?=
QUICK_FLAG := $(if $(QUICK),--quick,)

.PHONY: install lock run test docs fuzz lint bench clean

install: $(STAMP)

# The lock holds every package with its hash, so pip installs exactly those (--no-deps:
# nothing resolved at install time); the project goes in last, built by the locked
# setuptools (--no-build-isolation: no unpinned build environment).
$(STAMP): $(LOCK) pyproject.toml
	@$(PY) -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' \
		|| { echo "$(LOCK) is for Python 3.11; set PY=python3.11"; exit 1; }
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --no-deps --require-hashes -r $(LOCK)
	$(BIN)/python -m pip install -q --no-deps --no-build-isolation -e .
	$(BIN)/python -m pip check
	$(BIN)/python tools/lock.py check $(LOCK)
	# Compile the numba kernels now, so that the first run does not (lsrc_env/warmup.py).
	$(BIN)/python -m lsrc_env.warmup
	touch $(STAMP)

lock:
	$(PY) tools/lock.py lock --uploaded-prior-to $(LOCK_UPLOADED_PRIOR_TO) --out $(LOCK) \
		$(if $(UPGRADE),--upgrade,)

run: $(STAMP)
	$(BIN)/lsrc mission --config white_sands --out out/mission

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/pytest -n 2 -q

# The tables the code can make are written into the docs first (tools/doc_tables.py); then
# the site is built, --strict so that a broken link, anchor or docstring reference fails.
docs: $(STAMP)
	$(BIN)/python tools/doc_tables.py
	$(BIN)/mkdocs build --strict --site-dir site

# The long profile of the property-based fuzz suite (tests/test_fuzz.py; `make test` runs its
# short profile): over 20,000 cases, fresh random seeds each run, over configs, actions, file
# readers, the commands, output destinations, nesting, far coordinates, backends and the
# env's lifecycle; prints the outcomes and hypothesis' count of examples per test.
fuzz: $(STAMP)
	HYPOTHESIS_PROFILE=long LSRC_FUZZ_STATS=1 $(BIN)/pytest -q tests/test_fuzz.py \
		--hypothesis-show-statistics

lint: $(STAMP)
	$(BIN)/ruff check .

# One at a time: they time things, and the machine has 2 cores.
bench: $(STAMP)
	$(BIN)/python benchmarks/gp_update.py
	$(BIN)/python benchmarks/batched_gp.py $(QUICK_FLAG)
	$(BIN)/python benchmarks/vector_scale.py $(QUICK_FLAG)
	$(BIN)/python benchmarks/engine_glue.py $(QUICK_FLAG)
	$(BIN)/python benchmarks/torch_engine.py $(QUICK_FLAG)
	$(BIN)/python benchmarks/team_batch.py $(QUICK_FLAG)
	$(BIN)/python benchmarks/closed_loop_training.py $(QUICK_FLAG)
	$(BIN)/python benchmarks/train_throughput.py $(QUICK_FLAG)
	$(BIN)/python benchmarks/scale_throughput.py $(QUICK_FLAG)
	$(BIN)/python benchmarks/field_scale.py
	$(BIN)/python benchmarks/risk_map.py
	$(BIN)/python benchmarks/sensing_calibration.py
	$(BIN)/python benchmarks/risk_calibration.py
	$(BIN)/python benchmarks/terramechanics_tables.py
	$(BIN)/python benchmarks/truth_payload.py
	$(BIN)/python benchmarks/ames_ranking.py $(QUICK_FLAG)
	$(BIN)/python benchmarks/chrono_twin.py
	$(BIN)/python benchmarks/risk_model_error.py $(QUICK_FLAG)
	$(BIN)/python benchmarks/terrain_lookup.py
	$(BIN)/python benchmarks/mission_seeds.py $(QUICK_FLAG)
	$(BIN)/python benchmarks/planner_scenes.py $(QUICK_FLAG)
	$(BIN)/python benchmarks/env_throughput.py $(QUICK_FLAG)
	$(BIN)/python benchmarks/env_stages.py
	$(BIN)/python benchmarks/startup.py $(QUICK_FLAG)
	$(BIN)/python benchmarks/render_speed.py $(QUICK_FLAG)

clean:
	rm -rf $(VENV) out site .pytest_cache .ruff_cache
