#!/usr/bin/env bash
# Set up, then run the whole test suite (and the benchmarks in their short mode).
set -euo pipefail
cd "$(dirname "$0")"
./setup.sh
.venv/bin/python -m pytest -q "$@"
