"""The co-simulation FMU of the rack machine (tests/data/slewing_rack.toml: a slew driven by
a cylinder through rack and pinion, port reliefs at 25 MPa, a holding brake) against
``redyn.simulate`` of the same inputs held every 10 ms.

Two defects made its co-simulation 1.8e-5 rad off at rtol 1e-8 (``bench_fmu.py
--machines``), the other machines 1e-8 or better:

* redyn's BDF carried across communication points (``native/bdf.c``, carry mode) accepted
  a step's first Newton iterate on the last measured rate of convergence, and a rate never
  re-measured went stale while the swing accelerated with a chamber in its relief: 8.5e-6
  rad in the 2 s below (simulate at rtol 1e-8: 4e-8);
* the FMU switched the brake at the end of a step by the step's input only: a command that
  leaves the release threshold at t_k released it at t_k + 7.6e-8 s (the bisection's last
  bracket), simulate at t_k, where the held input jumps.
"""

from __future__ import annotations

import re
import zipfile
from pathlib import Path

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")

from fmu_runtime import Instance  # noqa: E402

import redyn  # noqa: E402
from redyn.export.fmu import build_fmu  # noqa: E402
from redyn.export.fmu.hold import held  # noqa: E402
from redyn.native.cache import compiler  # noqa: E402
from redyn.plant.simulate import valve_inputs  # noqa: E402

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler")
FILE = Path(__file__).parent / "data" / "slewing_rack.toml"
H = 0.01          # s, the communication step
STILL = {"boom": "0", "arm": "0", "bucket": "0"}


@pytest.fixture(scope="module")
def rack(tmp_path_factory, shared_cache):
    """(model, extracted FMU folder): FMI 2.0 co-simulation."""
    model = redyn.load_model(FILE)
    folder = tmp_path_factory.mktemp("rack")
    b = build_fmu(model, folder / "slewing_rack.fmu", 2, "cs")
    with zipfile.ZipFile(b.path) as zf:
        zf.extractall(folder / "unzipped")
    return model, folder / "unzipped"


def _co_simulate(rack, inputs, duration, rtol):
    """(slew angle d_swing (N,) at the communication points, the brake's switches
    [(t, state)] the FMU logged): the FMU stepped every H s, inputs set at each point."""
    model, path = rack
    n = round(duration / H)
    t = np.arange(n + 1) * H
    u = np.column_stack([s.evaluate(t) for s in valve_inputs(model, inputs)])
    inst = Instance(path, "cs")
    inst.fmu.setDebugLogging(True, [])
    inst.initialize({"rtol": rtol})
    d = [inst.get(["d_swing"])[0]]
    for k in range(n):
        inst.set({f"u_{a}": u[k, i] for i, a in enumerate(model.actuator_names)})
        inst.step(k * H, H)
        d.append(inst.get(["d_swing"])[0])
    found = [(float(m[2]), m[1]) for _, text in inst.messages
             if (m := re.match(r"swing brake (\w+) at t = (\S+) s", text))]
    inst.free()
    return np.array(d), found


def _simulate(model, inputs, duration, rtol):
    return redyn.simulate(model, inputs=held(model, H, inputs), rtol=rtol, output_period=H,
                          duration=duration)


def test_carried_bdf_keeps_the_slew_in_relief_at_rtol_1e_8(rack):
    """The swing driven from rest, its rod chamber in relief (29 MPa) for 2 s: the FMU at
    rtol 1e-8 within 1e-7 rad of simulate converged (rtol 1e-11); measured 2.1e-8 (simulate
    at rtol 1e-8: 4e-8). Before (bdf.c's carried Newton rate never re-measured): 8.5e-6."""
    model = rack[0]
    inputs = {"swing": "-8", **STILL}
    ref = _simulate(model, inputs, 2.0, 1e-11)
    d, _ = _co_simulate(rack, inputs, 2.0, 1e-8)
    i = model.actuator_names.index("swing")
    err = np.abs(d - ref.d[:, i]).max()
    print(f"slewing_rack, 2 s of swing in relief: FMU (rtol 1e-8) - converged = {err:.2g} rad")
    assert np.ptp(ref.d[:, i]) > 0.3 and ref.p_rod[:, i].max() > 28e6   # turned, in relief
    assert err < 1e-7


def test_the_brake_releases_where_the_held_command_leaves_the_threshold(rack):
    """The command jumps at 0.3 s (a communication point): the FMU releases the brake
    there, as simulate does (before: at 0.3 + 7.6e-8 s, at the end of the bisection of the
    step the old input still held at its start), and the two agree to 1e-9 rad at rtol
    1e-10."""
    model = rack[0]
    inputs = {"swing": "-8*step(t - 0.3)", **STILL}
    ref = _simulate(model, inputs, 1.0, 1e-10)
    d, found = _co_simulate(rack, inputs, 1.0, 1e-10)
    events = [(t, state) for t, state, _ in ref.brake["events"]]
    print(f"slewing_rack, release at 0.3 s: simulate {events}, FMU {found}")
    assert [s for _, s in found] == [s for _, s in events] == ["engaged", "released"]
    np.testing.assert_allclose([t for t, _ in found], [0.0, 0.3], rtol=0, atol=1e-12)
    err = np.abs(d - ref.d[:, model.actuator_names.index("swing")]).max()
    assert err < 1e-9, err
