#!/usr/bin/env bash
# The main job: set up, then the paper's section V on the built-in forging manipulator:
#   1. simulate the validation experiment (section V.C)           -> simulation.{csv,png,svg}
#   2. record it on the synthetic rig (spool dynamics, noise, 57 ms) -> measurement.csv
#   3. identify V01, V02, C_t, F_c, beta of both cylinders (V.B) -> identification.{csv,md},
#                                                                   forging_manipulator_identified.toml
#   4. validate the identified model against the record (Fig. 8) -> validation.{csv,png,svg}
# and what the sinusoid cannot determine, a designed experiment does (issue 16):
#   5. design 16 s of valve inputs (10 ms samples) for the same ten parameters, D-optimal
#      within the rig's limits, the valve spool modelled   -> design/design_inputs.csv,
#                                                             design_errors.csv, design.{md,png,svg}
#   6. record it on the same rig (seed 1), identify it with the spool modelled, validate
#                                    -> design/measurement.csv, identification.*, validation.*
#   7. identify the sinusoid's record with the spool modelled too, and compare what each
#      experiment determines            -> sinusoid_spool/identification.*, experiments.{md,csv}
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
"$redyn" design-experiment forging_manipulator --duration 16 --sample-period 0.01 \
    --spool-frequency 8 --out "$out/design" --force
"$redyn" synth forging_manipulator --seed 1 --inputs "$out/design/design_inputs.csv" \
    --out "$out/design/measurement.csv" --force
"$redyn" identify "$out/design/measurement.csv" --model forging_manipulator --spool-frequency 8 \
    --starts 1 --out "$out/design" --force
"$redyn" validate "$out/design/forging_manipulator_identified.toml" "$out/design/measurement.csv" \
    --spool-frequency 8 --out "$out/design" --force
"$redyn" identify "$out/measurement.csv" --model forging_manipulator --spool-frequency 8 \
    --starts 1 --out "$out/sinusoid_spool" --force
"$redyn" compare-identifications "sinusoid=$out/sinusoid_spool/identification.csv" \
    "designed=$out/design/identification.csv" --out "$out" --force
echo "main job done: figures and tables in $out/"
