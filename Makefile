# bumptool: every target bootstraps what it needs (venv, pip install, npm oracles).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
NPM_DIR := .npm-oracles
NPM_STAMP := $(NPM_DIR)/.installed

PY310 ?= $(shell for p in $$(command -v python3.10) $$HOME/.pyenv/versions/3.10.*/bin/python3.10; do \
	"$$p" -c 'import sys; assert sys.version_info[:2] == (3, 10)' 2>/dev/null && { echo "$$p"; break; }; done)
VENV310 := .venv310
PY310_TESTS := tests/test_names.py tests/test_cli_main.py tests/test_build_scene.py tests/test_images_exr.py \
	tests/test_ci_contract.py tests/test_heightfield.py tests/test_packing.py

.PHONY: setup test test-py310 demo bench bench-quick bench-docs clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev]'
	touch $(STAMP)

$(NPM_STAMP):
	mkdir -p $(NPM_DIR)
	cd $(NPM_DIR) && (test -f package.json || echo '{"private":true}' > package.json) && \
		npm install --no-audit --no-fund --silent gltf-validator@2.0.0-dev.3.10 mikktspace@1.1.1 meshoptimizer@1.3.0 ktx-parse@2.0.0
	touch $(NPM_STAMP)

setup: $(STAMP) $(NPM_STAMP)

test: setup
	$(PY) -m ruff check .
	$(PY) -m pytest -n 2 -q

# The oldest supported Python (requires-python): byte-compile everything, then the tests that cover
# the version-dependent code (TOML scenes via tomli, the CLI, images, kernels) in their own venv.
test-py310:
	@test -n "$(PY310)" || { echo "test-py310: no python3.10 found (set PY310=/path/to/python3.10)" >&2; exit 1; }
	test -x $(VENV310)/bin/python || $(PY310) -m venv $(VENV310)
	test -f $(VENV310)/.installed -a $(VENV310)/.installed -nt pyproject.toml || \
		{ $(VENV310)/bin/python -m pip install -q -e '.[dev]' && touch $(VENV310)/.installed; }
	$(VENV310)/bin/python -m compileall -q bumptool scripts
	$(VENV310)/bin/python -m pytest -q -p no:cacheprovider $(PY310_TESTS)

demo: $(STAMP)
	$(PY) -m bumptool build samples/scene.toml -o out
	@echo "previews: out/previews/<material>/<technique>.png (contact sheets: out/previews/*/sheet.png); GPU textures: out/textures/*.bc5.ktx2|dds; report: out/build-report.json"

bench: setup
	$(PY) -c 'import matplotlib' 2>/dev/null || $(PY) -m pip install -q -e '.[bench]'
	$(PY) -m bumptool bench -o bench-out
	$(PY) scripts/bench_docs.py bench-out

bench-quick: setup
	$(PY) -c 'import matplotlib' 2>/dev/null || $(PY) -m pip install -q -e '.[bench]'
	$(PY) -m bumptool bench --quick -o bench-out

bench-docs:
	$(PY) scripts/bench_docs.py bench-out

clean:
	rm -rf out bench-out .pytest_cache $(VENV310)
