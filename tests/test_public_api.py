"""The public API is pinned: removing or renaming a name is a deliberate act."""

import inspect

import redyn

PUBLIC = {
    "load_model", "builtin_models", "Model", "ModulePieces",
    "simulate", "Simulator", "SimulationResult", "HydraulicSystem", "SystemOptions",
    "Input", "ExpressionInput", "StepInput", "RampInput", "TableInput", "parse_input",
    "Measurement", "read_measurement", "write_measurement", "synthesize",
    "kalman_filter", "rts_smoother", "finite_difference_velocity", "VelocityEstimate",
    "identify", "IdentificationResult", "validate", "ValidationResult",
    "RedynError", "ModelFileError", "ExpressionError", "InputError", "MeasurementError",
    "SimulationError", "SingularConfigurationError", "UnreachableError", "OutputExistsError",
}


def test_all_is_pinned_and_importable():
    assert set(redyn.__all__) == PUBLIC
    for name in PUBLIC:
        assert getattr(redyn, name) is not None


def test_model_methods_and_signatures():
    for method in ("forward_dynamics", "joint_space", "actuator_space", "to_actuator",
                   "from_actuator", "kinematics", "modules", "points"):
        assert callable(getattr(redyn.Model, method))
    assert list(inspect.signature(redyn.Model.forward_dynamics).parameters) == [
        "self", "q", "qdot", "f"]
    params = inspect.signature(redyn.simulate).parameters
    assert list(params)[:5] == ["model", "inputs", "duration", "rtol", "atol"]
    assert params["rtol"].default == 1e-6


def test_errors_are_rooted_in_builtins():
    assert issubclass(redyn.ModelFileError, ValueError)
    assert issubclass(redyn.InputError, ValueError)
    assert issubclass(redyn.MeasurementError, ValueError)
    assert issubclass(redyn.SimulationError, RuntimeError)
    assert issubclass(redyn.SingularConfigurationError, ArithmeticError)
    assert issubclass(redyn.OutputExistsError, FileExistsError)
    for name in PUBLIC:
        obj = getattr(redyn, name)
        if isinstance(obj, type) and issubclass(obj, Exception):
            assert issubclass(obj, redyn.RedynError)
