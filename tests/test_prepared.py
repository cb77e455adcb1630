"""A repeated closed-loop run reuses its preparation (control/prepared.py, issue 27): the
same results, without parsing, sampling, checking the reference or marching the
feedforward again; a table (a file) and another reference are prepared anew."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from redyn.control import PIController, simulate_closed_loop
from redyn.control.prepared import reference_key, remembered
from redyn.errors import InputError

prepared = importlib.import_module("redyn.control.prepared")
closed_loop = importlib.import_module("redyn.control.closed_loop")

D0 = (1.30213126, 1.48235376)
MOVE = {"lift": f"{D0[0]} - 0.005*(1-cos(pi*t/0.5))", "horizontal": D0[1]}
PI = PIController(kp=1000.0, ki=500.0)


def _counting(monkeypatch, module, name):
    calls = []
    real = getattr(module, name)

    def counted(*a, **k):
        calls.append(1)
        return real(*a, **k)
    monkeypatch.setattr(module, name, counted)
    return calls


def test_reference_key_of_numbers_and_expressions_only():
    assert reference_key({"b": "1 + t", "a": 2}) == reference_key({"a": 2.0, "b": "1 + t"})
    assert reference_key({"a": "1 + t"}) != reference_key({"a": "1 + 2*t"})
    assert reference_key({"a": "table:x.csv"}) is None       # a file may change
    assert reference_key({"a": True}) is None
    assert reference_key(None) is None


def test_remembered_once_per_key_and_owner_read_only():
    cache, made, owner = {}, [], object()
    make = lambda: made.append(1) or (np.zeros(3), np.ones(2))   # noqa: E731
    a = remembered(cache, ("k",), owner, make)
    b = remembered(cache, ("k",), owner, make)
    assert a is b and len(made) == 1
    with pytest.raises(ValueError):
        a[0][0] = 1.0                        # a remembered array cannot be changed
    remembered(cache, ("k",), object(), make)  # another owner: made again
    remembered(cache, None, owner, make)       # no key: made each time
    assert len(made) == 3


def test_a_repeated_run_prepares_nothing_and_gives_the_same_result(forging, monkeypatch):
    first = simulate_closed_loop(forging, PI, 1e-3, MOVE, duration=0.3)
    sampled = _counting(monkeypatch, prepared, "trajectory")
    numbers = _counting(monkeypatch, closed_loop, "valve_numbers")
    again = simulate_closed_loop(forging, PI, 1e-3, MOVE, duration=0.3)
    assert sampled == [] and numbers == []
    np.testing.assert_array_equal(again.z, first.z)
    np.testing.assert_array_equal(again.u, first.u)
    other = {**MOVE, "lift": f"{D0[0]} - 0.004*(1-cos(pi*t/0.5))"}
    moved = simulate_closed_loop(forging, PI, 1e-3, other, duration=0.3)
    assert len(sampled) == 1                 # another reference: prepared anew
    assert np.abs(moved.d_ref[-1, 0] - first.d_ref[-1, 0]) > 1e-4


def test_the_feedforward_march_is_remembered(forging, monkeypatch):
    first = simulate_closed_loop(forging, "model-based", 1e-3, MOVE, duration=0.3)
    marched = _counting(monkeypatch, closed_loop, "feedforward")
    again = simulate_closed_loop(forging, "model-based", 1e-3, MOVE, duration=0.3)
    assert marched == []
    np.testing.assert_array_equal(again.u, first.u)
    heavier = simulate_closed_loop(forging, "model-based", 1e-3, MOVE, duration=0.3,
                                   parameters={"lift.viscous_friction": 2e5})
    assert len(marched) == 1                 # other parameters: marched anew
    assert not np.array_equal(heavier.u, first.u)


def test_a_table_is_read_again_and_a_bad_reference_still_refused(forging, tmp_path):
    f = tmp_path / "lift.csv"
    t = np.linspace(0, 1, 11)
    f.write_text("t,u\n" + "".join(f"{a},{D0[0]}\n" for a in t))
    ref = {"lift": f"table:{f}", "horizontal": D0[1]}
    held = simulate_closed_loop(forging, PI, 1e-3, ref, duration=0.3)
    f.write_text("t,u\n" + "".join(f"{a},{D0[0] - 0.002 * a}\n" for a in t))
    moved = simulate_closed_loop(forging, PI, 1e-3, ref, duration=0.3)
    assert held.d_ref[-1, 0] == pytest.approx(D0[0])
    assert moved.d_ref[-1, 0] == pytest.approx(D0[0] - 0.002 * 0.3, abs=1e-9)
    for _ in range(2):                       # (a refusal is not remembered as a success)
        with pytest.raises(InputError, match="leaves its stroke"):
            simulate_closed_loop(forging, PI, 1e-3, {"lift": "1.30 - 0.2*t"}, duration=3.0)


def test_what_make_shares_stays_writeable():
    shared = np.zeros(3)
    kept = remembered({}, ("k",), None, lambda: (shared, 1.0))
    shared[0] = 1.0                          # its owner can still write it
    assert kept[0][0] == 0.0 and not kept[0].flags.writeable
