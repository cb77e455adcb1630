#!/usr/bin/env bash
# The main job: set up, then run the paper's validation experiment (section V.C) on the
# built-in forging manipulator. Figures (PNG, SVG) and tables (CSV) go to ${1:-out}/.
set -euo pipefail
cd "$(dirname "$0")"
./setup.sh
out=${1:-out}
.venv/bin/redyn simulate forging_manipulator --out "$out" --force
