"""redyn: reduced closed-form dynamics of hydraulic manipulators with closed loops.

The public API is flat: import from ``redyn``; the modules behind it may move.
"""

from .errors import (ExpressionError, InputError, MeasurementError, ModelFileError,
                     OutputExistsError, RedynError, SimulationError,
                     SingularConfigurationError, UnreachableError)
from .estimate import VelocityEstimate, finite_difference_velocity, kalman_filter, rts_smoother
from .identify import IdentificationResult, identify
from .inputs import ExpressionInput, Input, RampInput, StepInput, TableInput, parse_input
from .io.measurement import Measurement, read_measurement, write_measurement
from .model import Model, ModulePieces, builtin_models, load_model
from .simulate import SimulationResult, Simulator, simulate
from .synth import synthesize
from .system import HydraulicSystem, SystemOptions
from .validate import ValidationResult, validate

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
    # errors
    "RedynError", "ModelFileError", "ExpressionError", "InputError", "MeasurementError",
    "SimulationError", "SingularConfigurationError", "UnreachableError", "OutputExistsError",
]
