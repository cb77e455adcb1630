"""redyn: reduced closed-form dynamics of hydraulic manipulators with closed loops."""

from .errors import (ExpressionError, InputError, MeasurementError, ModelFileError,
                     OutputExistsError,
                     RedynError, SimulationError, SingularConfigurationError,
                     UnreachableError)

__version__ = "0.1.0"
from .model import Model, builtin_models, load_model
