#!/usr/bin/env bash
# Set up, then run the whole test suite (and the benchmarks in their short mode), on two
# processes (pytest-xdist, one test file per process at a time) with redyn's libraries
# compiled at -O1 (REDYN_OPT; same results, half the compile time of the largest models).
set -euo pipefail
cd "$(dirname "$0")"
./setup.sh
export REDYN_OPT="${REDYN_OPT:--O1}"
.venv/bin/python -m pytest -q -n "${REDYN_TEST_WORKERS:-2}" --dist loadfile "$@"
