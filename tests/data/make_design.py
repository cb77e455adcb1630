"""Regenerate the golden designed experiment of tests/test_design.py (run from the root):

    .venv/bin/python tests/data/make_design.py

The forging manipulator, 16 s sampled every 10 ms, the ten default parameters, D-optimal,
the model with the synthetic rig's 8 Hz spool, default limits: design_inputs.csv (the
input table, as `redyn design-experiment` writes it) and design_errors.csv (the predicted
standard errors) in tests/data/design/.
"""

from pathlib import Path

from redyn.identification.design import design_experiment
from redyn.identification.design_output import _metadata, errors_text
from redyn.identification.excitation import write_input_table
from redyn.identification.synth import DEFAULT_SPOOL
from redyn.io.files import write_text
from redyn.plant.system import SystemOptions

HERE = Path(__file__).parent / "design"

if __name__ == "__main__":
    design = design_experiment("forging_manipulator", 16.0, 0.01,
                               options=SystemOptions(spool=DEFAULT_SPOOL))
    write_input_table(design.excitation, HERE / "design_inputs.csv", overwrite=True,
                      metadata=_metadata(design))
    write_text(HERE / "design_errors.csv", errors_text(design), overwrite=True)
    print(f"criterion {design.criterion_value:.6g}, {design.wall_seconds:.1f} s, "
          f"limits ok {design.limits_ok}")
