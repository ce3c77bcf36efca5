# Tandem: the two commands a newcomer needs are `make run` and `make test`.
# Both set up what is missing first (system packages, .venv) and are idempotent.
VENV := .venv
PY := $(VENV)/bin/python
export MS_ASSET_DIR ?= $(CURDIR)/.tandem/ms_assets

.PHONY: setup run test test-fast lint bench clean

setup:
	@./scripts/setup.sh

run: setup
	$(VENV)/bin/tandem serve --host 127.0.0.1 --port 8000

test: setup
	./scripts/test.sh

test-fast: setup
	$(PY) -m pytest -m "not slow" -q

lint: setup
	./scripts/check.sh

bench: setup
	$(VENV)/bin/tandem bench modules

clean:
	rm -rf $(VENV) .tandem .pytest_cache .mypy_cache .ruff_cache
