#!/usr/bin/env bash
# The static checks: import contracts, ruff (pyproject's [tool.ruff.lint] rules), mypy
# ([tool.mypy]: the packages protocol, sim, storage, policies, server, clients). Each runs even
# when an earlier one fails; the exit status is non-zero if any failed. `make lint` runs this.
# A cold mypy run (no .mypy_cache) takes about 30 s on two cores, a warm one about 1 s.
set -uo pipefail
cd "$(dirname "$0")/.."
failed=()
run() {
  printf '[check] %s\n' "$*"
  "$@" || failed+=("$1")
}
run .venv/bin/lint-imports
run .venv/bin/ruff check .
run .venv/bin/mypy
if [ ${#failed[@]} -gt 0 ]; then
  printf '[check] failed: %s\n' "${failed[*]}" >&2
  exit 1
fi
