"""The public API is pinned: removing or renaming a name, a keyword argument or a default
is a deliberate act (as python-control's kwargs tests do)."""

import inspect

import redyn
from redyn.plant.simulate import DEFAULT_RTOL

PUBLIC = {
    "load_model", "builtin_models", "Model", "ModulePieces",
    "simulate", "Simulator", "SimulationResult", "HydraulicSystem", "SystemOptions",
    "Input", "ExpressionInput", "StepInput", "RampInput", "TableInput", "parse_input",
    "Measurement", "read_measurement", "write_measurement", "synthesize",
    "kalman_filter", "rts_smoother", "finite_difference_velocity", "VelocityEstimate",
    "identify", "IdentificationResult", "validate", "ValidationResult",
    "weigh", "WeighResult",
    "design_experiment", "ExperimentDesign", "DesignLimits",
    "RedynError", "ModelFileError", "ExpressionError", "InputError", "MeasurementError",
    "SimulationError", "SingularConfigurationError", "UnreachableError", "OutputExistsError",
    "sweep", "SweepResult",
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
    # None: DEFAULT_RTOL, or the tolerance of a Simulator passed in
    assert params["rtol"].default is None and DEFAULT_RTOL == 1e-6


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


# Every public function and class of redyn.__all__, with its public methods: the parameters
# in order, "*" before the keyword-only ones, and each default's repr. Exceptions without an
# __init__ of their own take the built-in's arguments and are left out.
SIGNATURES = {
    "builtin_models": "",
    "ExpressionInput": "expr",
    "ExpressionInput.describe": "",
    "ExpressionInput.evaluate": "t",
    "ExpressionInput.parse": "text, where=None",
    "ExpressionInput.to_casadi": "t",
    "finite_difference_velocity": "t, y",
    "HydraulicSystem": "model, coordinates=None, options=None",
    "HydraulicSystem.equilibrium": "q, p_rod, p=None",
    "HydraulicSystem.parameter_vector": "parameters=None",
    "HydraulicSystem.experiment_state": "p=None, q=None",
    "HydraulicSystem.state": "q, qdot, p_cap, p_rod, spool=None, supply=None",
    "HydraulicSystem.state_names": "",
    "HydraulicSystem.static_forces": "q, p=None, strict=True",
    "HydraulicSystem.values": "p=None",
    "IdentificationResult":
        "names, values, nominal, std_errors, relative_std_errors, correlation, determined, "
        "identifiable, tolerance, max_relative_error, lower, upper, units, residual_rms, "
        "noise, noise_source, cost, chi2_per_dof, model_adequate, n_residuals, status, "
        "message, warnings, n_evaluations, n_jacobians, wall_seconds, compile_seconds, "
        "starts, nuisance, model_name, model_source, measurement_source, spool=None, "
        "truth=<factory>, predicted_std_errors=None, block_size=1, combinations=<factory>, "
        "base_prior=<factory>",
    "IdentificationResult.rows": "",
    "identify":
        "model, measurement, fit=None, bounds=None, starts=3, progress=None, *, seed=0, "
        "noise=None, use_pressures=True, tolerance=0.05, max_relative_error=0.5, rtol=1e-06, "
        "max_evaluations=40, options=None, parameters=None, max_fit_samples=2000",
    "design_experiment":
        "model, duration=16.0, sample_period=0.01, fit=None, criterion='D', *, "
        "parameters=None, options=None, limits=None, segment=0.5, levels=3, noise=None, "
        "use_pressures=True, sets=4, perturbation=0.3, seed=0, rtol=1e-06, initial_q=None, "
        "initial_rod_pressure=None, progress=None, status=None",
    "DesignLimits": "stroke_margin=0.03, pressure_floor=200000.0, pressure_ceiling=None, "
                    "voltage=None, bandwidth=None",
    "ExperimentDesign":
        "model_name, actuators, names, units, excitation, t, u, d, p_cap, p_rod, nominal, "
        "std_errors, relative_std_errors, set_values, set_relative_std_errors, "
        "worst_relative_std_errors, set_motion, criterion, criterion_value, tolerance, "
        "limits, limit_report, limits_ok, violations, noise, spool, n_integrations, "
        "wall_seconds, model_ref='', circuit='', start='', rejected=0, n_screened=0",
    "ExperimentDesign.rows": "",
    "Input": "",
    "Input.describe": "",
    "Input.evaluate": "t",
    "Input.to_casadi": "t",
    "kalman_filter":
        "t, y, position_noise=0.001, jerk_psd=0.003, quantization=0.0, *, initial_std=(1.0, "
        "1.0, 10.0)",
    "load_model": "name_or_path='forging_manipulator'",
    "Measurement":
        "t, u, d, actuators, p_cap=None, p_rod=None, v=None, metadata=<factory>, source=None",
    "Model": "mechanism",
    "Model.actuator_space": "d, ddot",
    "Model.check_toggle": "q",
    "Model.forward_dynamics": "q, qdot, f",
    "Model.from_actuator": "d, ddot, reference=None",
    "Model.joint_space": "q, qdot",
    "Model.kinematics": "q",
    "Model.modules": "q",
    "Model.points": "q",
    "Model.positions": "q",
    "Model.to_actuator": "q, qdot",
    "Model.transmission_angles": "q",
    "Model.transmission_series": "Q",
    "ModelFileError": "message, path=None, field=None",
    "InputError": "message='', argument=None",
    "ModulePieces": "name, kind, D, H_C, g, J, H",
    "OutputExistsError": "paths",
    "parse_input": "spec, where, quantity='voltage'",
    "RampInput": "t_start, t_end, start, end",
    "RampInput.describe": "",
    "RampInput.evaluate": "t",
    "RampInput.to_casadi": "t",
    "read_measurement": "path, actuators=None, min_samples=10",
    "rts_smoother":
        "t, y, position_noise=0.001, jerk_psd=0.003, quantization=0.0, *, initial_std=(1.0, "
        "1.0, 10.0)",
    "simulate":
        "model, inputs=None, duration=None, rtol=None, atol=None, *, output_period=0.01, "
        "initial_q=None, initial_rod_pressure=None, z0=None, parameters=None, "
        "coordinates=None, options=None, compile=True, method=None, progress=None, "
        "simulator=None, controller=None, control_period=None, reference=None, noise=None, "
        "quantization=None, seed=0",
    "SimulationError": "message, t=None, state=None, result=None",
    "SimulationResult":
        "t, u, z, d, ddot, dddot, p_cap, p_rod, q_a, q_b, force, pressure_force, friction, "
        "end_stop, x_v, q, qdot, qddot, actuators, coordinates, state_names, status='ok', "
        "message='', stats=<factory>, warnings=(), supply=<factory>, coordinate_units=(), "
        "rotary=(), brake=<factory>",
    "SimulationResult.columns": "",
    "SimulationResult.unit": "key, actuator",
    "SimulationResult.series": "",
    "SimulationResult.to_csv": "path, overwrite=False",
    "sweep": "model, parameters=None, inputs=None, metrics=None, n=None, seed=0, *, "
             "from_identification=None, reference=None, duration=None, rtol=None, atol=None, "
             "output_period=0.01, series=False, coordinates=None, method=None, scheduler=None, "
             "workers=None, batch_size=None, run_time_limit=60.0, progress=None",
    "SweepResult": "columns, variables, metrics, actuators, units, t=None, d=None, "
                   "reference=None, metadata=<factory>, stats=<factory>",
    "SweepResult.rows": "",
    "SweepResult.to_csv": "path, overwrite=False",
    "SweepResult.to_parquet": "path, overwrite=False",
    "Simulator": "system, inputs, rtol, atol, compile=True, max_steps=200000, method=None",
    "Simulator.integrator": "grid, rtol=None, atol=None",
    "Simulator.ode_parameters": "p, t0",
    "Simulator.outputs": "t, Z, U, p",
    "Simulator.step": "x0s, p, t0, grid, notes=None, rtol=None, atol=None, deadline=None",
    "SingularConfigurationError": "message, q=None",
    "StepInput": "t_step, before, after",
    "StepInput.describe": "",
    "StepInput.evaluate": "t",
    "StepInput.to_casadi": "t",
    "synthesize":
        "model='forging_manipulator', seed=1, perturbation=0.3, "
        "spool=SpoolDynamics(natural_frequency=50.26548245743669, damping=0.7), "
        "position_noise=0.0005, quantization=0.0001, pressure_noise=50000.0, "
        "sample_period=None, duration=None, *, inputs=None, parameters=None, "
        "include_velocity=False, rtol=1e-08, payload=None, payload_com=None, "
        "initial_rod_pressure=None",
    "SystemOptions":
        "coulomb_smoothing=0.001, dp_laminar=100000.0, cavitation_pressure=0.0, spool=None, "
        "valve_overrides=()",
    "SystemOptions.valve_override": "cylinder",
    "TableInput": "t, u, source",
    "TableInput.describe": "",
    "TableInput.evaluate": "t",
    "TableInput.from_csv": "path, column=None, quantity='voltage'",
    "TableInput.to_casadi": "t",
    "validate":
        "model, measurement, parameters=None, *, noise=None, rtol=1e-06, options=None, "
        "oversample=5, max_lag=0.5, jerk_psd=None, settle=1.0, tail=0.5, "
        "initial_rod_pressure=None",
    "ValidationResult":
        "t, actuators, d_measured, d_model, v_model, kalman, rts, rts_model, "
        "finite_difference, v_measured, p_cap_measured, p_rod_measured, p_cap_model, "
        "p_rod_model, simulation, metrics, max_error_percent, max_position_error_percent, "
        "max_velocity_error_percent, max_raw_velocity_error_percent, window, noise, "
        "parameters=<factory>, model_name='', measurement_source=''",
    "ValidationResult.metric": "actuator, signal, reference=None",
    "ValidationResult.series_to_csv": "path, overwrite=False",
    "ValidationResult.summary": "",
    "ValidationResult.to_csv": "path, overwrite=False",
    "VelocityEstimate":
        "t, position, velocity, acceleration, position_std, velocity_std, acceleration_std, "
        "method",
    "write_measurement": "path, m, overwrite=False",
    "Model.actuator_regressor": "d, ddot, dddot",
    "Model.base_parameters": "count=60, seed=0",
    "Model.inertial_vector": "parameters=None",
    "Model.regressor": "q, qdot, qddot",
    "weigh": "model, record, tare=None, *, com=False, window=0.3, stroke_margin=0.005, "
             "options=None, parameters=None",
    "WeighResult":
        "model_name, body, mass, std_error, com, com_std_error, friction, residual_rms, "
        "actuators, t_running, mass_running, std_running, samples, total_samples, tared, "
        "window, source='', notes=<factory>, std_statistical=nan, std_method=nan, "
        "com_z=None, com_z_std_error=None",
    "WeighResult.summary": "",
}


def _signature(f, skip_self: bool = False) -> str:
    out, star = [], False
    params = list(inspect.signature(f).parameters.values())
    for p in params[1:] if skip_self else params:
        if p.kind is p.VAR_POSITIONAL:
            out.append("*" + p.name)
            star = True
            continue
        if p.kind is p.VAR_KEYWORD:
            out.append("**" + p.name)
            continue
        if p.kind is p.KEYWORD_ONLY and not star:
            out.append("*")
            star = True
        out.append(p.name if p.default is p.empty else f"{p.name}={p.default!r}")
    return ", ".join(out)


def _public_signatures() -> dict[str, str]:
    found = {}
    for name in redyn.__all__:
        obj = getattr(redyn, name)
        if not inspect.isclass(obj):
            found[name] = _signature(obj)
            continue
        if issubclass(obj, BaseException) and "__init__" not in vars(obj):
            continue
        found[name] = _signature(obj)
        for attr, f in vars(obj).items():
            if attr.startswith("_"):
                continue
            if inspect.isfunction(f):
                found[f"{name}.{attr}"] = _signature(f, skip_self=True)
            elif isinstance(f, (classmethod, staticmethod)):
                found[f"{name}.{attr}"] = _signature(getattr(obj, attr))
    return found


def test_keyword_arguments_and_defaults_are_pinned():
    found = _public_signatures()
    assert set(found) == set(SIGNATURES), (sorted(set(found) - set(SIGNATURES)),
                                           sorted(set(SIGNATURES) - set(found)))
    for name, sig in SIGNATURES.items():
        assert found[name] == sig, f"{name}({found[name]})"


def test_one_name_per_concept():
    """A parameter-override mapping is `parameters` wherever it is taken; the names an
    identification fits are `fit`; one default tolerance."""
    for f in (redyn.simulate, redyn.synthesize, redyn.validate, redyn.identify,
              redyn.sweep, redyn.HydraulicSystem.parameter_vector):
        assert "parameters" in inspect.signature(f).parameters, f
    assert "fit" in inspect.signature(redyn.identify).parameters
    assert {"fit", "parameters"} <= set(inspect.signature(redyn.design_experiment).parameters)
    for f in (redyn.identify, redyn.validate):
        assert inspect.signature(f).parameters["rtol"].default == DEFAULT_RTOL
