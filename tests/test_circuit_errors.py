"""Bad values of the hydraulic circuit in a model file: each is a ModelFileError naming the
file and the field (tests/data/crane_circuit.toml with one change each)."""

from pathlib import Path

import pytest

import redyn
from redyn.errors import InputError, ModelFileError
from redyn.plant.system import HydraulicSystem

FILE = Path(__file__).parent / "data" / "crane_circuit.toml"
LIFT_PA = 'PA = { area = "6 mm^2", overlap = 0.02 }'
LAW = 'law = "1.8e9*(1 - 0.9*exp(-p/5e6))"      # beta_e(p), p absolute in Pa'
JIB_VALVE = 'kind = "4/3"\nvalve_gain = 0.1\ndischarge_coefficient = 0.65'
SUPPLY = 'kind = "constant"\npressure = "16 MPa"'
LS = ('kind = "load_sensing"\nmargin = "2 MPa"\nflow_limit = "60 L/min"\n'
      'max_pressure = "20 MPa"\nline_volume = "1 L"')

CASES = {
    "negative edge area": (LIFT_PA, 'PA = { area = "-6 mm^2", overlap = 0.02 }',
                           "actuators.lift.valve.PA.area", "positive"),
    "discharge coefficient above one": ("discharge_coefficient = 0.6",
                                        "discharge_coefficient = 1.2",
                                        "actuators.lift.valve.discharge_coefficient",
                                        r"\(0, 1\]"),
    "law not positive in the working range": (LAW, 'law = "1.8e9*(1 - exp(-p/5e6))"',
                                              "hydraulics.fluid.law", "non-positive"),
    "law not positive in a given range": (LAW, (LAW + '\npressure_range = ["0 MPa", "50 MPa"]')
                                          .replace("0.9", "1.0"),
                                          "hydraulics.fluid.law", "non-positive"),
    "law with an unknown name": (LAW, 'law = "1.8e9*q"', "hydraulics.fluid.law", "q"),
    "overlap out of range": (LIFT_PA, 'PA = { area = "6 mm^2", overlap = 1.5 }',
                             "actuators.lift.valve.PA.overlap", "-1, 1"),
    "edge table decreasing": ('x = [0.0, 0.02, 0.5, 1.0]', 'x = [0.0, 0.6, 0.5, 1.0]',
                              "actuators.lift.valve.PB.x", "increase"),
    "edge table negative": ('"0 mm^2", "0 mm^2", "2.5 mm^2"', '"0 mm^2", "-1 mm^2", "2.5 mm^2"',
                            "actuators.lift.valve.PB.area", "negative"),
    "edge with area and flow gain": (LIFT_PA, 'PA = { area = "6 mm^2", flow_gain = 1e-7 }',
                                     "actuators.lift.valve.PA.flow_gain", "exactly one"),
    "coefficients of a linear edge": (LIFT_PA, 'PA = { area = "6 mm^2", coefficients = [1] }',
                                      "actuators.lift.valve.PA.coefficients",
                                      "'polynomial'"),
    "a field of another valve kind": (JIB_VALVE, JIB_VALVE + '\nrated_flow = "40 L/min"',
                                      "actuators.jib.valve.rated_flow", "'servo'"),
    "a field of another fluid kind": (LAW, LAW + "\nair_fraction = 0.01",
                                      "hydraulics.fluid.air_fraction", "'entrained_air'"),
    "a field of another supply kind": (SUPPLY, SUPPLY + '\nmargin = "2 MPa"',
                                       "hydraulics.supply.margin", "'load_sensing'"),
    "damping of a first-order spool": ("spool_bandwidth = 20.0",
                                       "spool_bandwidth = 20.0\nspool_damping = 0.7",
                                       "actuators.jib.valve.spool_damping", "second_order"),
    "unknown valve kind": (JIB_VALVE, JIB_VALVE.replace("4/3", "5/3"),
                           "actuators.jib.valve.kind", "unknown valve kind"),
    "leakage beyond any machine": ("leakage = 2.0e-13", "leakage = 1e300",
                                   "actuators.lift.leakage", "beyond the 1e"),
    "tank pressure beyond any machine": ('tank_pressure = "2 bar"', 'tank_pressure = "1e300 bar"',
                                         "hydraulics.tank_pressure", "beyond the 1e"),
    "static friction below Coulomb": ('static_friction = "450 N"', 'static_friction = "200 N"',
                                      "actuators.lift.static_friction", "at least"),
    "Coulomb friction of a viscous one": ('friction = "viscous"',
                                          'friction = "viscous"\ncoulomb_friction = 10.0',
                                          "actuators.jib.coulomb_friction", "stribeck"),
    "the paper's valve fields with a valve table": ('friction = "viscous"',
                                                    'friction = "viscous"\nvalve_gain = 0.1',
                                                    "actuators.jib.valve_gain", "[valve]"),
    "a single-rod cylinder with equal areas": ('cylinder = "double_rod"\narea_cap = "12.0',
                                               'area_cap = "12.0',
                                               "actuators.jib.area_rod", "double_rod"),
    "negative dead volume": ("dead_volume_cap = 0.0\ndead_volume_rod = 0.0\nleakage = 1.0e-13",
                             ("dead_volume_cap = -1e-4\ndead_volume_rod = 0.0\n"
                             "leakage = 1.0e-13"), "actuators.jib.dead_volume_cap", "≥ 0"),
    "negative barrel mass": (('barrel = { mass = 0.0, com = 0.0, inertia = 0.0 }\n'
                             'rod = { mass = 0.0, com = 0.0, inertia = 0.0 }\ns_min = 1.85'),
                             ('barrel = { mass = -1.0, com = 0.0, inertia = 0.0 }\n'
                             'rod = { mass = 0.0, com = 0.0, inertia = 0.0 }\ns_min = 1.85'),
                             "actuators.jib.barrel.mass", "negative"),
    "supply pressure below tank": ('pressure = "16 MPa"', 'pressure = "1 bar"',
                                   "hydraulics.supply.pressure", "exceed"),
    "compensator on a load-sensing supply": (
        SUPPLY, LS, "actuators.lift.valve.compensator_dp", "load-sensing"),
    "velocity without pressures": (
        ('initial_pressures = { lift = { cap = "8 MPa", rod = "2 MPa" }, jib = { cap = "3 MPa",'
        ' rod = "4 MPa" } }'), ('initial_rod_pressure = "2 MPa"\n'
        'initial_velocity = { theta1 = 0.0, theta2 = 0.0 }'),
        "experiment.initial_velocity", "initial_pressures"),
    "supply pressure of a constant supply": (
        "sample_period = 0.01", "sample_period = 0.01\ninitial_supply_pressure = 1e7",
        "experiment.initial_supply_pressure", "state"),
    "a polynomial edge that goes negative": (
        "coefficients = [0.5, 0.5]", "coefficients = [-0.5, 1.5]",
        "actuators.lift.valve.AT.coefficients", "must not decrease"),
    "a polynomial edge that closes again": (
        "coefficients = [0.5, 0.5]", "coefficients = [1.5, 1.0, -1.5]",
        "actuators.lift.valve.AT.coefficients", "must not decrease"),
    "the law's p as a parameter": ("[model]", "[parameters]\np = 5e6\n\n[model]",
                                   "parameters.p", "pressure p"),
    "a fluid table of negative pressures": (
        LAW.replace("law = ", "# law = "), 'pressure = ["-1 MPa", "10 MPa"]\n'
        'bulk_modulus = ["1.0 GPa", "1.5 GPa"]', "hydraulics.fluid.pressure", "absolute"),
    "initial pressure above the supply": ('lift = { cap = "8 MPa"', 'lift = { cap = "80 MPa"',
                                          "experiment.initial_pressures.lift.cap",
                                          "above the supply"),
    "both initial forms": ("sample_period = 0.01",
                           'sample_period = 0.01\ninitial_rod_pressure = "2 MPa"',
                           "experiment.initial_rod_pressure", "exactly one"),
}


def variant(tmp_path, old, new, name="v"):
    text = FILE.read_text()
    assert old in text, old
    path = tmp_path / f"{name}.toml"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize("case", list(CASES))
def test_bad_value_names_file_and_field(tmp_path, case):
    old, new, field, words = CASES[case]
    if case == "a fluid table of negative pressures":
        new = new.replace("# law = ", "")
        old, new = LAW, new
        path = variant(tmp_path, 'kind = "formula"', 'kind = "table"')
        path.write_text(path.read_text().replace(LAW, new))
    elif case == "compensator on a load-sensing supply":    # the lift valve: compensated
        new_valve = ('kind = "pressure_compensated"\nvalve_gain = 0.1\ngmax_cap = 2e-5\n'
                     'gmax_rod = 2e-5\ncompensator_dp = "1 MPa"\n')
        text = FILE.read_text().replace(new, new)
        start = text.index("[actuators.lift.valve]\n") + len("[actuators.lift.valve]\n")
        end = text.index("[actuators.jib]")
        text = text[:start] + new_valve + "\n" + text[end:]
        path = tmp_path / "ls.toml"
        path.write_text(text.replace(old, new))
    elif case != "a fluid table of negative pressures":
        path = variant(tmp_path, old, new)
    with pytest.raises(ModelFileError, match=words) as err:
        redyn.load_model(path)
    assert err.value.path == str(path) and err.value.field == field, str(err.value)


def test_zero_dead_volume_on_a_chamber_that_empties(tmp_path):
    # the boom's range down to 0 deg takes the lift cylinder to its retracted end
    path = variant(tmp_path, "range = [10.0, 50.0]", "range = [-5.0, 50.0]")
    with pytest.raises(ModelFileError, match="empties") as err:
        redyn.load_model(path)
    assert err.value.path == str(path)
    assert err.value.field == "actuators.lift.dead_volume_cap", str(err.value)
    # with a dead volume it loads
    fixed = variant(tmp_path, "range = [10.0, 50.0]\n", "range = [-5.0, 50.0]\n", "w")
    text = fixed.read_text().replace("dead_volume_cap = 0.0", 'dead_volume_cap = "0.1 L"', 1)
    fixed.write_text(text)
    assert redyn.load_model(fixed).mechanism.actuators["lift"].hydraulics.dead_volume_cap > 0


def test_bad_parameter_overrides_are_refused(tmp_path):
    s = HydraulicSystem(redyn.load_model(FILE))
    for name, value, words in (("lift.valve.discharge_coefficient", 1.5, r"\(0, 1\]"),
                               ("lift.valve.PA.overlap", -1.0, r"\(-1, 1\)"),
                               ("lift.valve.PA.area", -1e-6, "> 0"),
                               ("lift.static_friction", 100.0, "at least"),
                               ("supply.pressure", 1e5, "exceed")):
        with pytest.raises(InputError, match=words):
            s.parameter_vector({name: value})


COMPENSATED = ('kind = "pressure_compensated"\nvalve_gain = 0.1\ngmax_cap = 2e-5\n'
               'gmax_rod = 2e-5\ncompensator_dp = "{dp}"\n')


def compensated_lift(tmp_path, dp, supply=None, name="pc"):
    """The crane with a pressure-compensated lift valve of compensator_dp dp (a quantity)."""
    text = FILE.read_text()
    start = text.index("[actuators.lift.valve]\n") + len("[actuators.lift.valve]\n")
    text = text[:start] + COMPENSATED.format(dp=dp) + "\n" + text[text.index("[actuators.jib]"):]
    if supply:
        text = text.replace(SUPPLY, supply)
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


PUMP = ('kind = "pump_relief"\npump_flow = "30 L/min"\nrelief_setting = "15 MPa"\n'
        'relief_override = "1.5 MPa"\nline_volume = "0.5 L"')


@pytest.mark.parametrize("supply, dp", [(None, "16 MPa"), (PUMP, "17 MPa")])
def test_a_compensator_above_the_supply_is_refused_at_load(tmp_path, supply, dp):
    path = compensated_lift(tmp_path, dp, supply)
    with pytest.raises(ModelFileError, match="below the supply's highest") as err:
        redyn.load_model(path)
    assert err.value.path == str(path)
    assert err.value.field == "actuators.lift.valve.compensator_dp", str(err.value)
    s = HydraulicSystem(redyn.load_model(compensated_lift(tmp_path, "1 MPa", supply, "ok")))
    with pytest.raises(InputError, match="lift.valve.compensator_dp must be below"):
        s.parameter_vector({"lift.valve.compensator_dp": 17e6})


def test_an_initial_supply_pressure_above_the_relief_is_refused(tmp_path):
    path = variant(tmp_path, SUPPLY, PUMP)
    path.write_text(path.read_text().replace(
        "sample_period = 0.01", 'sample_period = 0.01\ninitial_supply_pressure = "90 MPa"'))
    with pytest.raises(ModelFileError, match="outside") as err:
        redyn.load_model(path)
    assert err.value.field == "experiment.initial_supply_pressure", str(err.value)


def test_a_range_past_the_stroke_says_so(tmp_path):
    path = variant(tmp_path, "range = [10.0, 50.0]", "range = [-60.0, 50.0]")
    with pytest.raises(ModelFileError, match=r"leaves its stroke by [\d.]+ mm past its "
                       "retracted end") as err:
        redyn.load_model(path)
    assert err.value.field == "actuators.lift.dead_volume_cap"
    assert "within -" not in str(err.value)


def test_a_zero_dead_volume_set_as_a_parameter_is_checked():
    s = HydraulicSystem(redyn.load_model("forging_manipulator"))
    with pytest.raises(InputError, match="lift.dead_volume_rod' is zero, but the rod chamber "
                       "empties"):
        s.parameter_vector({"lift.dead_volume_rod": 0.0})
    s.parameter_vector({"lift.dead_volume_cap": 0.0})   # 237 mm from its end: allowed


def test_gigapascal_and_the_other_pressure_units(tmp_path):
    from redyn.io.units import to_si

    assert to_si(1.6, "GPa", "pressure") == 1.6e9
    assert [to_si(1.0, u, "pressure") for u in ("MPa", "kPa", "bar")] == [1e6, 1e3, 1e5]
    path = variant(tmp_path, LAW, 'law = "1.6e9 + 0*p"')
    text = path.read_text().replace('kind = "formula"', 'kind = "constant"').replace(
        'law = "1.6e9 + 0*p"', 'bulk_modulus = "1.6 GPa"')
    path.write_text(text)
    assert HydraulicSystem(redyn.load_model(path)).nominal["fluid.bulk_modulus"] == 1.6e9
