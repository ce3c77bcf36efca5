#!/usr/bin/env bash
# The whole suite: the static checks (import contracts, ruff, mypy: scripts/check.sh), then
# pytest (slow tests included, benchmarks excluded). A failed check fails the run, after pytest
# has run too, so one red run shows everything that is wrong.
set -uo pipefail
cd "$(dirname "$0")/.."
export MS_ASSET_DIR=${MS_ASSET_DIR:-$PWD/.tandem/ms_assets}
./scripts/check.sh
checks=$?
.venv/bin/python -m pytest -q --durations=30 "$@"  # the slowest 30: where the suite's time goes
tests=$?
if [ "$checks" -ne 0 ]; then
  echo "[test] the static checks failed (see [check] above)" >&2
  exit 1
fi
exit "$tests"
