"""redyn: reduced closed-form dynamics of hydraulic manipulators with closed loops.

The public API is flat: import from ``redyn``; the modules behind it may move.
"""

from redyn.simulation import simulate
from redyn.errors import (
                     ExpressionError,
                     InputError,
                     MeasurementError,
                     ModelFileError,
                     OutputExistsError,
                     RedynError,
                     SimulationError,
                     SingularConfigurationError,
                     UnreachableError,
)
from redyn.identification.design import ExperimentDesign, design_experiment
from redyn.identification.design_limits import DesignLimits
from redyn.identification.estimate import (
                     VelocityEstimate,
                     finite_difference_velocity,
                     kalman_filter,
                     rts_smoother,
)
from redyn.identification.identify import IdentificationResult, identify
from redyn.identification.synth import synthesize
from redyn.identification.validate import ValidationResult, validate
from redyn.identification.weigh import WeighResult, weigh
from redyn.io.load import builtin_models, load_model
from redyn.io.measurement import Measurement, read_measurement, write_measurement
from redyn.mechanics.model import Model, ModulePieces
from redyn.plant.inputs import (
                     ExpressionInput,
                     Input,
                     RampInput,
                     StepInput,
                     TableInput,
                     parse_input,
)
from redyn.plant.simulate import SimulationResult, Simulator
from redyn.plant.system import HydraulicSystem, SystemOptions
from redyn.sweep.api import sweep
from redyn.sweep.table import SweepResult

__version__ = "0.1.0"

__all__ = [
    # models
    "load_model", "builtin_models", "Model", "ModulePieces",
    # simulation
    "simulate", "Simulator", "SimulationResult", "HydraulicSystem", "SystemOptions",
    "Input", "ExpressionInput", "StepInput", "RampInput", "TableInput", "parse_input",
    # measurements, estimation, identification, validation
    "Measurement", "read_measurement", "write_measurement", "synthesize",
    "kalman_filter", "rts_smoother", "finite_difference_velocity", "VelocityEstimate",
    "identify", "IdentificationResult", "validate", "ValidationResult",
    "weigh", "WeighResult",
    # designed identification experiments
    "design_experiment", "ExperimentDesign", "DesignLimits",
    # sweeps and Monte Carlo (on Dask)
    "sweep", "SweepResult",
    # errors
    "RedynError", "ModelFileError", "ExpressionError", "InputError", "MeasurementError",
    "SimulationError", "SingularConfigurationError", "UnreachableError", "OutputExistsError",
]
