#!/usr/bin/env bash
# The whole suite: import contracts, then pytest (slow tests included, benchmarks excluded).
set -euo pipefail
cd "$(dirname "$0")/.."
export MS_ASSET_DIR=${MS_ASSET_DIR:-$PWD/.tandem/ms_assets}
.venv/bin/lint-imports
exec .venv/bin/python -m pytest -q "$@"
