# bumptool: every target bootstraps what it needs (venv, pip install, npm oracles).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
NPM_DIR := .npm-oracles
NPM_STAMP := $(NPM_DIR)/.installed

.PHONY: setup test demo bench bench-quick bench-docs clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev]'
	touch $(STAMP)

$(NPM_STAMP):
	mkdir -p $(NPM_DIR)
	cd $(NPM_DIR) && (test -f package.json || echo '{"private":true}' > package.json) && \
		npm install --no-audit --no-fund --silent gltf-validator@2.0.0-dev.3.10 mikktspace@1.1.1 meshoptimizer@1.3.0
	touch $(NPM_STAMP)

setup: $(STAMP) $(NPM_STAMP)

test: setup
	$(PY) -m ruff check .
	$(PY) -m pytest -n 2 -q

demo: $(STAMP)
	$(PY) -m bumptool build samples/scene.toml -o out
	@echo "previews: out/previews/<material>/<technique>.png (contact sheets: out/previews/*/sheet.png); report: out/build-report.json"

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
	rm -rf out bench-out .pytest_cache
