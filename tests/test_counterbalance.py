"""The counterbalance valve (redyn.hydraulics.counterbalance): the series law against the
exact two-orifice solution, the check-valve and closed states, the model-file section,
and the luffing boom lowering its overrunning load with and without it."""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest
from scipy.optimize import brentq

import redyn
from redyn import ModelFileError
from redyn.hydraulics import CounterbalanceValve
from redyn.hydraulics.orifice import orifice_flow
from redyn.plant.simulate import simulate

RHO, P_T = 870.0, 3e5
BOOM_TEXT = (resources.files("redyn.models") / "luffing_boom.toml").read_text()
SECTION = BOOM_TEXT[BOOM_TEXT.index("\n# Load-holding valve"):BOOM_TEXT.index("\n[experiment]")]
LOWER = {"lift": "-6*step(t-2)*(1-step(t-6))"}      # lower for 4 s, then hold


def valve(**kw) -> CounterbalanceValve:
    args = dict(side="cap", setting=10e6, pilot_ratio=2.0, area=5e-5, density=RHO,
                opening_band=5e6)
    args.update(kw)
    return CounterbalanceValve(**args)


def test_series_flow_is_the_exact_two_orifice_solution():
    """Valve edge and relief in series: the flow through both, with the pressure between
    them solved for, equals Q_v Q_c / sqrt(Q_v² + Q_c²) (turbulent drops on both)."""
    cb = valve()
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(20):
        p_load, p_pilot = rng.uniform(6e6, 15e6), rng.uniform(2e6, 6e6)
        a_valve = rng.uniform(1e-5, 5e-5)
        a_relief = cb.area * float(cb.opening(p_load, p_pilot))
        q_valve = -float(orifice_flow(a_valve, p_load - P_T, RHO, 1e5))    # the edge alone
        got = float(cb.series_flow(q_valve, p_load, p_pilot, P_T))

        def mismatch(p_mid):
            through_relief = float(orifice_flow(a_relief, p_load - p_mid, RHO, 1e5))
            return through_relief - float(orifice_flow(a_valve, p_mid - P_T, RHO, 1e5))
        p_mid = brentq(mismatch, P_T, p_load, xtol=1e-6)
        exact = float(orifice_flow(a_valve, p_mid - P_T, RHO, 1e5))
        if min(p_load - p_mid, p_mid - P_T) > 1e5:                    # both turbulent
            assert got == pytest.approx(-exact, rel=1e-9)
            checked += 1
    assert checked >= 15


def test_inflow_passes_the_check_valve_and_a_closed_relief_holds():
    cb = valve()
    assert float(cb.series_flow(2e-3, 4e6, 0.0, P_T)) == 2e-3           # in: unchanged
    assert float(cb.opening(4e6, 2e6)) == 0                             # 4 + 2*2 < 10 MPa
    assert float(cb.series_flow(-2e-3, 4e6, 2e6, P_T)) == 0            # out: held
    assert float(cb.opening(6e6, 5e6)) == 1                             # 6 + 10 > 15 MPa
    assert float(cb.series_flow(-2e-3, 6e6, 5e6, P_T)) < 0
    assert float(cb.opening(12e6, 0.0)) > 0                            # a relief at P_set


@pytest.mark.parametrize("kw,field", [({"side": "top"}, "side"), ({"setting": -1.0}, "setting"),
                                      ({"pilot_ratio": 0.0}, "pilot_ratio")])
def test_bad_parameters_name_the_field(kw, field):
    with pytest.raises(ModelFileError) as info:
        valve(**kw)
    assert info.value.field == field


@pytest.mark.parametrize("old,new,field,word", [
    ('side = "cap"', 'side = "top"', "actuators.lift.counterbalance.side", "cap"),
    ('setting = "10 MPa"', 'setting = "-10 MPa"', "actuators.lift.counterbalance.setting",
     "positive"),
    ("pilot_ratio = 2.0", "pilot_ration = 2.0", "actuators.lift.counterbalance", "pilot_rati"),
    ("area = 5.0e-5", 'area = "5 L"', "actuators.lift.counterbalance.area", "unit"),
])
def test_bad_model_file_section(tmp_path, old, new, field, word):
    assert BOOM_TEXT.count(old) == 1
    path = tmp_path / "boom.toml"
    path.write_text(BOOM_TEXT.replace(old, new))
    with pytest.raises(ModelFileError) as info:
        redyn.load_model(str(path))
    assert str(path) in str(info.value) and field in str(info.value) and word in str(info.value)


@pytest.fixture(scope="module")
def without(tmp_path_factory):
    """The built-in luffing boom with its counterbalance section taken out."""
    path = tmp_path_factory.mktemp("boom") / "boom_without_cbv.toml"
    path.write_text(BOOM_TEXT.replace(SECTION, ""))
    return redyn.load_model(str(path))


def test_the_built_in_boom_has_one(boom):
    cb = boom.mechanism.actuators["lift"].hydraulics.counterbalance
    assert (cb.side, cb.setting, cb.pilot_ratio, cb.area, cb.opening_band) == (
        "cap", 10e6, 2.0, 5e-5, 5e6)


def test_lowering_an_overrunning_load(boom, without):
    """Without the valve the boom falls faster than the pump fills the rod side: the rod
    chamber cavitates. With it, the boom lowers at the meter-in flow (q_b / A2) and the
    rod side stays pressurized (it pilots the valve open)."""
    free = simulate(without, LOWER, duration=10)
    assert any(w.startswith("cavitation in the rod chamber of 'lift'") for w in free.warnings)
    held = simulate(boom, LOWER, duration=10)
    assert held.status == "ok" and held.warnings == ()
    assert held.p_rod[:, 0].min() > 1e6
    a_rod = boom.mechanism.actuators["lift"].hydraulics.area_rod
    k = (held.t > 3) & (held.t < 6)
    np.testing.assert_allclose(held.ddot[k, 0].mean(), -held.q_b[k, 0].mean() / a_rod, rtol=0.02)
    assert held.ddot[k, 0].std() < 0.05 * abs(held.ddot[k, 0].mean())   # no limit cycle
    assert free.d[held.t.searchsorted(6.0), 0] < held.d[held.t.searchsorted(6.0), 0]


def test_it_holds_the_load_when_nothing_pilots_it(boom, without):
    """Lowering commanded while the supply (2.8 MPa) cannot raise the rod side enough to
    pilot the valve open (P_cap + 2 P_rod stays within 1 % of the 5 MPa band of the 10 MPa
    setting): the boom holds, moving only by the oil's compressibility; without the valve
    it sinks."""
    run = dict(inputs={"lift": "-6"}, duration=3.0, parameters={"supply_pressure": 2.8e6},
               initial_rod_pressure=0.3e6)
    held, fell = simulate(boom, **run), simulate(without, **run)
    opening = held.p_cap[:, 0] + 2.0 * held.p_rod[:, 0]
    assert opening.max() < 10e6 + 0.01 * 5e6
    assert np.abs(held.d[:, 0] - held.d[0, 0]).max() < 1e-3
    assert fell.d[0, 0] - fell.d[-1, 0] > 0.05


class StubValve:
    """A valve whose flows are given numbers (q_a, q_b), to test the wrapper alone."""

    valve_gain = 0.1

    def __init__(self, q_a, q_b):
        self.q = (q_a, q_b)

    def flows(self, u, p1, p2, p_supply, p_tank):
        return self.q

    def spool_flows(self, x_v, p1, p2, p_supply, p_tank):
        return self.q


@pytest.mark.parametrize("method", ["flows", "spool_flows"])
def test_the_wrapper_acts_on_its_own_side_with_the_other_chamber_as_pilot(method):
    """Rod side: q_b out is throttled with P1 as the pilot, q_a passes untouched; cap side
    the mirror image. Both entry points (with and without spool dynamics) are wrapped."""
    from redyn.hydraulics import CounterbalancedValve

    p1, p2, ps = 5e6, 7e6, 20e6
    for side, (p_load, p_pilot) in (("rod", (p2, p1)), ("cap", (p1, p2))):
        cb = valve(side=side, setting=16e6)     # 7 + 2*5 = 17 and 5 + 2*7 = 19 MPa: opening
        outflow = -1e-3
        stub = StubValve(outflow, 2e-3) if side == "cap" else StubValve(2e-3, outflow)
        q_a, q_b = getattr(CounterbalancedValve(stub, cb), method)(1.0, p1, p2, ps, P_T)
        expected = float(cb.series_flow(outflow, p_load, p_pilot, P_T))
        assert -1e-3 < expected < 0
        held, free = (q_a, q_b) if side == "cap" else (q_b, q_a)
        assert float(held) == pytest.approx(expected, rel=1e-12) and float(free) == 2e-3
        # the pilot is the other chamber: swapping the pressures changes the opening
        assert float(cb.opening(p_load, p_pilot)) != float(cb.opening(p_pilot, p_load))
    assert CounterbalancedValve(StubValve(0, 0), valve()).valve_gain == 0.1


def test_raising_is_untouched(boom, without):
    """Raising fills the holding chamber through the check valve: the same run exactly."""
    a, b = simulate(boom), simulate(without)
    np.testing.assert_array_equal(a.z, b.z)


def test_a_high_pilot_ratio_oscillates(tmp_path):
    """The known instability of counterbalance valves, reproduced: pilot ratio 4 turns
    the lowering into a limit cycle (velocity swinging by more than its mean)."""
    path = tmp_path / "boom_ratio4.toml"
    path.write_text(BOOM_TEXT.replace("pilot_ratio = 2.0", "pilot_ratio = 4.0"))
    r = simulate(redyn.load_model(str(path)), LOWER, duration=6, output_period=2e-3)
    v = r.ddot[(r.t > 4) & (r.t < 6), 0]
    assert v.std() > abs(v.mean())


def test_its_parameters_are_named_like_the_other_hydraulic_ones(boom, tmp_path):
    """"lift.counterbalance.pilot_ratio" overrides the file's value in a simulation (the
    same run as a file that says so), and the identification's writer puts a new value
    into the file's [actuators.lift.counterbalance] table."""
    from redyn.identification.model_update import updated_model_text
    from redyn.plant.system import HydraulicSystem

    system = HydraulicSystem(boom)
    names = [n for n in system.parameter_names if ".counterbalance." in n]
    assert names == [f"lift.counterbalance.{k}" for k in ("setting", "pilot_ratio", "area",
                                                          "opening_band")]
    assert system.nominal["lift.counterbalance.setting"] == 10e6
    path = tmp_path / "boom_ratio3.toml"
    path.write_text(BOOM_TEXT.replace("pilot_ratio = 2.0", "pilot_ratio = 3.0"))
    by_file = simulate(redyn.load_model(str(path)), LOWER, duration=4)
    by_override = simulate(boom, LOWER, duration=4,
                           parameters={"lift.counterbalance.pilot_ratio": 3.0})
    np.testing.assert_allclose(by_override.z, by_file.z, rtol=1e-9, atol=1e-9)
    with pytest.raises(redyn.InputError, match="must be finite and > 0"):
        simulate(boom, LOWER, duration=1, parameters={"lift.counterbalance.area": 0.0})
    text = updated_model_text(BOOM_TEXT, {"lift.counterbalance.setting": 12e6})
    path.write_text(text)
    assert redyn.load_model(str(path)).mechanism.actuators["lift"].hydraulics \
        .counterbalance.setting == 12e6
