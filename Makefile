# PRT Bake: set-up and common jobs. `make test` and `make demo` are all a new machine needs.
SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python
# scripts and benches find the core, the test helpers and the dev tools here (no sys.path edits in code)
RUN := PYTHONPATH=.:tests:scripts $(PY)
STAMP := $(VENV)/.installed

.PHONY: test test-core test-lts demo bench study clean validate package fuzz

# Python 3.13: bpy >= 5.1 ships cp313 wheels only. Look it up on PATH, then through pyenv.
PYTHON313 := $(shell \
  for c in "$$PYTHON313" python3.13 "$$(command -v pyenv >/dev/null && PYENV_VERSION=3.13.0 pyenv which python3.13 2>/dev/null)"; do \
    [ -n "$$c" ] && PYENV_VERSION=3.13.0 "$$c" -c 'import sys; assert sys.version_info[:2] == (3, 13)' 2>/dev/null && { echo "$$c"; break; }; \
  done)

# Python 3.11 for the Blender 4.2 LTS check (bpy 4.2 is cp311 only).
PYTHON311 := $(shell \
  for c in "$$PYTHON311" python3.11 python3; do \
    [ -n "$$c" ] && "$$c" -c 'import sys; assert sys.version_info[:2] == (3, 11)' 2>/dev/null && { echo "$$c"; break; }; \
  done)
LTS_VENV := .venv-lts
LTS_STAMP := $(LTS_VENV)/.installed

$(STAMP): requirements.txt requirements-dev.txt
	@if [ -z "$(PYTHON313)" ]; then \
	  echo "error: Python 3.13 not found (bpy 5.3.1 needs it). Install it, or set PYTHON313=/path/to/python3.13." >&2; exit 1; fi
	PYENV_VERSION=3.13.0 $(PYTHON313) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements-dev.txt
	touch $(STAMP)

test: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m pytest

test-core: $(STAMP)
	$(PY) -m pytest tests/core

# the generated-scene and stored-data suites with many more examples than make test's fixed corpus
fuzz: $(STAMP)
	PRT_FUZZ_EXAMPLES=200 $(PY) -m pytest tests/hard_cases/test_generated_scenes.py tests/core/test_stored_data_fuzz.py

$(LTS_STAMP): requirements-lts.txt
	@if [ -z "$(PYTHON311)" ]; then \
	  echo "error: Python 3.11 not found (bpy 4.2 LTS needs it). Set PYTHON311=/path/to/python3.11." >&2; exit 1; fi
	$(PYTHON311) -m venv $(LTS_VENV)
	$(LTS_VENV)/bin/python -m pip install --quiet --upgrade pip
	$(LTS_VENV)/bin/python -m pip install --quiet -r requirements-lts.txt
	touch $(LTS_STAMP)

# Blender 4.2 LTS (the manifest's minimum): the core suite plus install, bake and node-group smoke
# tests, and the built zip installed, baking and running its command.
test-lts: $(LTS_STAMP)
	$(LTS_VENV)/bin/python -m pytest -p no:cacheprovider tests/core tests/blender/test_registration.py \
	  tests/blender/test_manifest.py tests/blender/test_smoke.py tests/blender/test_package.py

demo: $(STAMP)
	$(RUN) scripts/demo.py --out out

study: $(STAMP)
	$(RUN) scripts/study.py --out out/study

bench: $(STAMP)
	$(RUN) bench/bench_sh.py
	$(RUN) bench/bench_transport.py
	$(RUN) bench/bench_reuse.py
	$(RUN) bench/bench_memory.py
	$(RUN) bench/bench_planner.py
	$(RUN) bench/bench_prediction.py
	$(RUN) bench/bench_bounce.py
	$(RUN) bench/bench_texels.py
	$(RUN) bench/bench_glossy.py

validate: $(STAMP)
	$(PY) scripts/package.py --validate-source

clean:
	rm -rf $(VENV) $(LTS_VENV) out .pytest_cache

package: $(STAMP)
	$(PY) scripts/package.py --out out/package
