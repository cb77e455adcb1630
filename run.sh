#!/usr/bin/env bash
# The main job: set up, then the paper's section V on the built-in forging manipulator:
#   1. simulate the validation experiment (section V.C)           -> simulation.{csv,png,svg}
#   2. record it on the synthetic rig (spool dynamics, noise, 57 ms) -> measurement.csv
#   3. identify V01, V02, C_t, F_c, beta of both cylinders (V.B) -> identification.{csv,md},
#                                                                   forging_manipulator_identified.toml
#   4. validate the identified model against the record (Fig. 8) -> validation.{csv,png,svg}
# Everything lands in ${1:-out}/; a rerun replaces only these files.
set -euo pipefail
cd "$(dirname "$0")"
./setup.sh
out=${1:-out}
redyn=.venv/bin/redyn
"$redyn" simulate forging_manipulator --out "$out" --force
"$redyn" synth forging_manipulator --seed 1 --out "$out/measurement.csv" --force
"$redyn" identify "$out/measurement.csv" --model forging_manipulator --out "$out" --force
"$redyn" validate "$out/forging_manipulator_identified.toml" "$out/measurement.csv" --out "$out" --force
echo "main job done: figures and tables in $out/"
