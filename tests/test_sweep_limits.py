"""Sweeps refuse what they cannot do before any work (issue 23): sizes beyond one rule per
quantity, a wrong scheduler address or service (bounded waits, local servers on 127.0.0.1
only), an unknown heat-map metric, a damaged identification table; a run past its
wall-time limit stops as failed with what it computed."""

from __future__ import annotations

import http.server
import threading
import time

import numpy as np
import pytest
from commands import run_cli

import redyn
from redyn.sweep import scheduler as sched
from redyn.sweep.spec import MAX_RUNS, Covariance, design, parse_spec

distributed = pytest.importorskip("distributed")


# -- sizes -------------------------------------------------------------------------------------
def test_every_size_is_bounded_before_anything_is_allocated():
    with pytest.raises(redyn.InputError, match=f"at most {MAX_RUNS} runs"):
        design({"a": "uniform(0, 1)"}, n=10_000_000)
    with pytest.raises(redyn.InputError, match="a grid of 10000000 points"):
        parse_spec("1:2:10000000", "parameter 'a'")
    with pytest.raises(redyn.InputError, match=r"100000000 runs \(10000 x 10000\)"):
        design({"a": "1:2:10000", "b": "1:2:10000"})          # MemoryError before
    with pytest.raises(redyn.InputError, match="a list of"):
        parse_spec(list(range(MAX_RUNS + 1)), "parameter 'a'")
    names, X = design({"a": "1:2:10", "b": "uniform(0, 1)"}, n=10)
    assert X.shape == (100, 2)


def test_the_command_line_refuses_sizes_and_values_with_exit_2(tmp_path):
    cases = [(["--n", "10000000", "--param", "lift.coulomb_friction=uniform(1e3, 2e3)"],
              "at most 100000 runs"),
             (["--param", "lift.coulomb_friction=1:2:10000000"], "a grid of 10000000"),
             (["--param", "lift.coulomb_friction=1:2:10000",
               "--param", "lift.viscous_friction=1:2:10000"], "100000000 runs"),
             (["--heatmap", "bogus", "--param", "lift.coulomb_friction=1:2:2"],
              "--heatmap bogus: not a metric column"),
             (["--heatmap", "max_error_lift", "--param", "lift.coulomb_friction=1:2:2"],
              "needs a sweep over a 2-D grid"),
             (["--run-time-limit", "-1"], "--run-time-limit"),
             (["--run-time-limit", "inf"], "--run-time-limit"),
             (["--output-period", "1e-9"], "samples"),
             (["--duration", "1e9"], "a duration of 1e+09 s"),     # simulate's wording
             (["--rtol", "0"], "rtol must lie in"), (["--rtol", "nan"], "rtol must lie in")]
    for argv, message in cases:
        r = run_cli("sweep", *argv, "--workers", "0", "--out", str(tmp_path / "o"),
                    cwd=tmp_path)
        assert r.returncode == 2 and message in r.stderr, (argv, r.stderr)
        assert "Traceback" not in r.stderr
    assert not list(tmp_path.glob("o/*"))                   # nothing written


# -- the scheduler -----------------------------------------------------------------------------
def test_addresses_are_refused_before_the_model_is_read(tmp_path):
    for address, message in [("garbage address", "not a scheduler address"),
                             ("http://127.0.0.1:1", "http address is a web page"),
                             ("udp://127.0.0.1:8786", "unknown protocol 'udp'"),
                             ("tcp://127.0.0.1:99999", "not in 1..65535"),
                             ("tcp://127.0.0.1:1", "cannot connect")]:
        # the model file does not exist: the address is checked first
        r = run_cli("sweep", "missing.toml", "--scheduler", address, "--out", "o",
                    cwd=tmp_path)
        assert r.returncode == 2 and message in r.stderr, (address, r.stderr)
        assert "missing.toml" not in r.stderr and "Traceback" not in r.stderr
    with pytest.raises(redyn.InputError, match="not a scheduler address"):
        redyn.sweep("forging_manipulator", scheduler="garbage address")


def test_an_address_is_connected_once_and_the_client_closed_after_one_pass(monkeypatch):
    """sweep(scheduler=address) connects, runs its body once on that Client (it used to
    call itself again with the Client) and closes it, after a refusal too."""
    from redyn.sweep import api, engine

    calls = {"connect": [], "run": [], "closed": 0, "sweep": 0}

    class Client:                       # (the runs go to this process: workers=0)
        def close(self):
            calls["closed"] += 1

    client, real_run, real_sweep = Client(), engine.run, api.sweep

    def run(job, X, acts, scheduler, workers, batch_size, progress):
        calls["run"].append(scheduler)
        return real_run(job, X, acts, None, 0, batch_size, progress)

    def counted(*args, **kwargs):
        calls["sweep"] += 1
        return real_sweep(*args, **kwargs)

    monkeypatch.setattr(engine, "connect", lambda a: calls["connect"].append(a) or client)
    monkeypatch.setattr(engine, "run", run)
    monkeypatch.setattr(api, "sweep", counted)
    address = "tcp://127.0.0.1:8786"
    r = counted("forging_manipulator", {"bulk_modulus": [1.2e9, 1.4e9]}, duration=0.2,
                reference=False, scheduler=address)
    assert list(r.status) == ["ok", "ok"]
    assert calls == {"connect": [address], "run": [client], "closed": 1, "sweep": 1}
    with pytest.raises(redyn.InputError, match="a duration of 1e"):
        counted("forging_manipulator", duration=1e9, scheduler=address)
    assert calls["closed"] == 2 and calls["sweep"] == 2


@pytest.mark.parametrize("kwargs", [
    {"duration": 0.0}, {"duration": float("nan")}, {"duration": "1"},
    {"duration": 2e5, "output_period": 10.0}, {"duration": 12.0, "output_period": 1e-9},
    {"output_period": -1.0}, {"rtol": 0.0}, {"rtol": True}, {"rtol": float("nan")},
    {"atol": -1.0}, {"atol": float("inf")}])
def test_a_sweeps_run_sizes_are_refused_in_simulates_words(forging, kwargs):
    """One check of a run's duration, samples and tolerances (``simulate.check_run``):
    the same message from sweep as from simulate (sweep had its own wording)."""
    with pytest.raises(redyn.InputError) as want:
        redyn.simulate(forging, **kwargs)
    with pytest.raises(redyn.InputError) as got:
        redyn.sweep(forging, workers=0, reference=False, **kwargs)
    assert str(got.value) == str(want.value)


@pytest.fixture
def quick(monkeypatch):
    monkeypatch.setattr(sched, "GREETING_TIMEOUT", 1.0)
    monkeypatch.setattr(sched, "WORKER_TIMEOUT", 2.0)
    monkeypatch.setattr(sched.probe, "__defaults__", (sched.CONNECT_TIMEOUT, 1.0))
    monkeypatch.setattr(sched.wait_for_workers, "__defaults__", (2.0,))


def test_an_http_port_is_refused_within_the_greeting_timeout(tmp_path, quick):
    server = http.server.HTTPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        start = time.perf_counter()
        r = run_cli("sweep", "missing.toml", "--scheduler",
                    f"tcp://127.0.0.1:{server.server_port}", "--out", "o", cwd=tmp_path)
        assert time.perf_counter() - start < 10          # hung > 150 s before
        assert r.returncode == 2 and "not a Dask scheduler" in r.stderr, r.stderr
    finally:
        server.shutdown()
        server.server_close()


def test_a_scheduler_without_workers_is_refused_in_bounded_time(tmp_path, quick):
    from distributed import LocalCluster

    with LocalCluster(n_workers=0, host="127.0.0.1", dashboard_address=None,
                      processes=True) as cluster:
        sched.probe(cluster.scheduler_address)            # a real scheduler greets
        start = time.perf_counter()
        r = run_cli("sweep", "missing.toml", "--scheduler", cluster.scheduler_address,
                    "--out", "o", cwd=tmp_path)
        assert time.perf_counter() - start < 20
        assert r.returncode == 2 and "has no worker (waited 2 s)" in r.stderr, r.stderr
        from distributed import Client

        with Client(cluster.scheduler_address) as client:       # a Client given: bounded too
            with pytest.raises(redyn.InputError, match="has no worker"):
                redyn.sweep("forging_manipulator", {"bulk_modulus": [1.2e9]}, duration=0.5,
                            scheduler=client, reference=False)


# -- identification tables ---------------------------------------------------------------------
HEADER = ("parameter,unit,nominal,identified,std_error,relative_std_error_percent,"
          "change_percent,lower,upper,determined,identifiable")
GOOD = ["lift.coulomb_friction,N,3000.0,3000.0,150.0,5.0,0.0,0.0,30000.0,true,true",
        "lift.viscous_friction,N s/m,20000.0,20000.0,2000.0,10.0,0.0,0.0,2e6,true,false"]


def _table(tmp_path, rows, header=HEADER, name="identification.csv"):
    path = tmp_path / name
    path.write_text("\n".join([header] + rows) + "\n")
    return path


def test_identification_tables_are_checked_cell_by_cell(tmp_path):
    cov = Covariance.from_identification(_table(tmp_path, GOOD))
    assert cov.names == ("lift.coulomb_friction", "lift.viscous_friction")
    np.testing.assert_allclose(np.sqrt(np.diag(cov.cov)), [150.0, 2000.0])
    bad = {
        "maybe": ([GOOD[0].replace("true,true", "maybe,true")], "neither true nor false"),
        "short": ([GOOD[0].rsplit(",", 2)[0]], "cells, the header has"),
        "twice": ([GOOD[0], GOOD[0]], "appears twice"),
        "nan": ([GOOD[0].replace("3000.0,3000.0", "3000.0,nan")], "NaN"),
        "inf": ([GOOD[0].replace("3000.0,3000.0", "3000.0,inf")], "not finite"),
        "sd_nan": ([GOOD[0].replace(",150.0,", ",nan,")], "NaN"),
        "sd_neg": ([GOOD[0].replace(",150.0,5.0", ",-1,-0.0333333333")], ">= 0"),
        "sd_inf": ([GOOD[0].replace(",150.0,5.0", ",inf,inf")], "infinite"),
        "sd_huge": ([GOOD[0].replace(",150.0,", ",1e300,")], "std_error / |identified|"),
        "ident": ([GOOD[0].replace("true,true", "false,true")], "identifiable but not"),
    }
    for case, (rows, message) in bad.items():
        path = _table(tmp_path, rows, name=f"{case}.csv")
        with pytest.raises(redyn.InputError, match=message) as err:
            Covariance.from_identification(path)
        assert path.name in str(err.value), case
    with pytest.raises(redyn.InputError, match="no column 'std_error'"):
        Covariance.from_identification(_table(tmp_path, GOOD, HEADER.replace(
            "std_error,rel", "sd,rel"), "nostd.csv"))
    garbage = tmp_path / "garbage.csv"
    garbage.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(redyn.InputError, match="not a UTF-8 text file"):
        Covariance.from_identification(garbage)
    undetermined = GOOD[0].replace(",150.0,5.0", ",inf,inf").replace("true,true",
                                                                    "false,false")
    assert Covariance.from_identification(_table(tmp_path, [undetermined, GOOD[1]],
                                                 name="u.csv")).names == (
        "lift.viscous_friction",)


def test_compare_identifications_refuses_garbage_and_leaves_gaps_empty(tmp_path):
    a = _table(tmp_path, GOOD, name="a.csv")
    other = _table(tmp_path, [GOOD[1], GOOD[1].replace("lift.viscous", "lift.leakage")],
                   name="b.csv")
    alien = _table(tmp_path, [GOOD[0].replace("lift.coulomb_friction", "arm.mass")],
                   name="c.csv")
    nan = _table(tmp_path, [GOOD[0].replace("3000.0,3000.0", "3000.0,nan")], name="n.csv")
    for argv, message in [([f"x={a}", f"x={other}"], "label 'x'"),
                          ([f"x={a}", f"y={alien}"], "no parameter in common"),
                          ([f"x={a}", f"y={nan}"], "NaN"),
                          ([f"x,y={a}"], "must be letters")]:
        r = run_cli("compare-identifications", *argv, "--out", "o", cwd=tmp_path)
        assert r.returncode == 2 and message in r.stderr, (argv, r.stderr)
    r = run_cli("compare-identifications", f"x={a}", f"y={other}", "--out", "o",
                cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    text = (tmp_path / "o" / "experiments.csv").read_text()
    assert "nan" not in text
    row = [ln for ln in text.splitlines() if ln.startswith("lift.leakage")][0]
    assert row.split(",")[1:4] == ["", "", ""]               # not fitted by x


# -- a run past its wall-time limit ------------------------------------------------------------
def test_a_run_past_its_wall_time_limit_stops_as_failed():
    """bulk_modulus = 1e30 took 363 s in a sweep; now it stops at the limit, keeping what
    it computed, and the sweep's other runs are untouched."""
    r = redyn.sweep("forging_manipulator", {"bulk_modulus": [1.2e9, 1e30]}, duration=3.0,
                    workers=0, run_time_limit=1.0, reference=False, series=True)
    assert list(r.status) == ["ok", "failed"], r["message"]
    assert "wall-time limit of 1 s" in r["message"][1]
    assert 0 < r["t_end"][1] < 3.0 and np.isfinite(r.d[1][0]).all()
    assert r.stats["wall_seconds"] < 30
    with pytest.raises(redyn.InputError, match="run_time_limit"):
        redyn.sweep("forging_manipulator", run_time_limit=0.0, workers=0)
