"""Sweeps on Dask (``redyn.sweep``): the design, covariance draws, failures, a real local
cluster (two worker processes on 127.0.0.1) against serial ``redyn.simulate``, a worker
killed mid-sweep, the command line. Small run counts and short runs (2 s)."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import numpy as np
import pytest

import redyn
from redyn.cli import main
from redyn.sweep import Covariance, Distribution, Grid
from redyn.sweep.api import sweep
from redyn.sweep.spec import design, parse_spec

distributed = pytest.importorskip("distributed")

MODEL = "forging_manipulator"
DURATION = 2.0
INPUTS = {"lift": "-(a*sin(pi*t/3) + 3.8)"}      # `a` is swept: an input's number


@pytest.fixture(scope="module")
def model():
    return redyn.load_model(MODEL)


@pytest.fixture(scope="module")
def cluster():
    """Two single-threaded worker processes, loopback only."""
    from redyn.sweep.engine import local_cluster

    c = local_cluster(2)
    try:
        yield c
    finally:
        c.close()


def test_specs_and_design_are_parsed_and_seeded():
    assert parse_spec("1e3:5e3:3", "x") == Grid((1e3, 3e3, 5e3))
    assert parse_spec("1, 2*pi", "x") == Grid((1.0, 2 * np.pi))
    assert parse_spec("normal(2e7, 1e6)", "x") == Distribution("normal", 2e7, 1e6)
    assert parse_spec("3.5", "x") == 3.5
    for bad in ("uniform(2, 1)", "gamma(1, 2)", "1:2:x", "normal(1)", "__import__('os')"):
        with pytest.raises(redyn.RedynError):
            parse_spec(bad, "x")
    spec = {"g": "1:3:3", "u": "uniform(0, 1)", "l": "lognormal(2, 0.1)"}
    names, X = design(spec, n=4, seed=7)
    assert names == ("g", "u", "l") and X.shape == (12, 3)
    assert list(X[:, 0]) == [1.0] * 4 + [2.0] * 4 + [3.0] * 4
    np.testing.assert_array_equal(X[:4, 1:], X[4:8, 1:])       # common random numbers
    np.testing.assert_array_equal(design(spec, n=4, seed=7)[1], X)
    assert not np.array_equal(design(spec, n=4, seed=8)[1], X)
    with pytest.raises(redyn.InputError, match="give n"):
        design({"u": "uniform(0, 1)"})


def test_guided_batches_cover_every_run_once_and_shrink():
    from redyn.sweep.engine import MAX_BATCH, MIN_BATCH, batch_bounds

    for n_runs, n_workers in [(1000, 2), (1000, 1), (100, 4), (12, 2), (3, 2), (1, 8)]:
        bounds = batch_bounds(n_runs, n_workers)
        assert [r for a, b in bounds for r in range(a, b)] == list(range(n_runs))
        sizes = [b - a for a, b in bounds]
        assert sizes == sorted(sizes, reverse=True) and max(sizes) <= MAX_BATCH
        assert len(bounds) >= min(n_runs, 3 * n_workers)
    sizes = [b - a for a, b in batch_bounds(1000, 2)]
    assert sizes[0] == MAX_BATCH and MIN_BATCH >= sizes[-1] and len(sizes) < 40
    assert batch_bounds(10, 2, 3) == [(0, 3), (3, 6), (6, 9), (9, 10)]
    assert batch_bounds(0, 2) == []


def test_packed_batches_give_the_records_back(model):
    from redyn.sweep import runs
    from redyn.sweep.metrics import check_metrics

    names, X = design({"lift.coulomb_friction": [2e3, 4e3], "bulk_modulus": [1.2e9, -1.0]})
    source = Path(model.mechanism.source)
    job = runs.Job(str(source), source.read_text(encoding="utf-8"),
                   (("lift", "-3.8"), ("horizontal", "0")), names, 0.5, 1e-6, None, 0.01,
                   None, None, check_metrics(None), None, True)
    records = runs.run_batch(job, 5, X)
    packed = runs.pack(job, 5, records)
    assert isinstance(packed[4], np.ndarray) and packed[5].shape[0] == len(X)
    again = runs.unpack(job, packed, X)
    assert [r["status"] for r in again] == ["ok", "error", "ok", "error"]
    for a, b in zip(records, again):
        assert list(a) == list(b) and a["run"] == b["run"]
        for k in a:
            if isinstance(a[k], str):
                assert a[k] == b[k]
            else:
                assert type(a[k]) is type(b[k]) and np.array_equal(a[k], b[k], equal_nan=True)


def _identification(folder, names, values, sd, corr):
    """An identification.csv and .md as ``redyn identify`` writes them (report.py)."""
    rows = ["parameter,unit,nominal,identified,std_error,relative_std_error_percent,"
            "change_percent,lower,upper,determined,identifiable"]
    for n, v, s in zip(names, values, sd):
        rows.append(f"{n},N,{v},{v},{s},{100 * s / v},0,0.0,{100 * v},true,true")
    (folder / "identification.csv").write_text("\n".join(rows) + "\n")
    md = ["## Correlation", "", "| | " + " | ".join(str(i + 1) for i in range(len(names)))
          + " |", "|---|" + "---|" * len(names)]
    md += [f"| {i + 1} {n} | " + " | ".join(f"{c:+.2f}" for c in corr[i]) + " |"
           for i, n in enumerate(names)]
    (folder / "identification.md").write_text("\n".join(md) + "\n")
    return folder / "identification.csv"


def test_covariance_draws_reproduce_the_identification(tmp_path):
    names = ("lift.coulomb_friction", "lift.viscous_friction", "horizontal.coulomb_friction")
    values, sd = np.array([3e3, 2e4, 2e3]), np.array([150.0, 2e3, 100.0])
    corr = np.array([[1.0, -0.6, 0.3], [-0.6, 1.0, 0.0], [0.3, 0.0, 1.0]])
    cov = Covariance.from_identification(_identification(tmp_path, names, values, sd, corr))
    assert cov.names == names and cov.note.startswith("correlations from the report")
    n = 4000
    got_names, X = design({}, n=n, seed=3, covariance=cov)
    assert got_names == names
    S, C = np.cov(X.T), np.outer(sd, sd) * corr
    # Standard errors of the sample mean and covariance of a normal sample.
    se_mean = sd / np.sqrt(n)
    se_cov = np.sqrt((np.outer(np.diag(C), np.diag(C)) + C**2) / (n - 1))
    assert np.all(np.abs(X.mean(axis=0) - values) < 4 * se_mean)
    assert np.all(np.abs(S - C) < 4 * se_cov)
    np.testing.assert_array_equal(design({}, n=n, seed=3, covariance=cov)[1], X)


def test_covariance_draws_parameters_of_very_different_scales(tmp_path):
    """An identification of two cylinders (tests/data/palletizer.toml, its designed
    record): leakages (1e-13 m³/(s Pa)), dead volumes (5e-5 m³) and frictions (σ ~ 100 N)
    together. The square root of the covariance is taken of the correlations, so each
    keeps its own spread (one eigh in SI units drowned the leakages' variances, 1e-30,
    in the rounding of the frictions': every draw fell outside the leakage's bounds and
    ``redyn sweep --from-identification`` refused, "the covariance is too wide")."""
    names = tuple(f"{c}.{p}" for c in ("lift", "tilt") for p in (
        "dead_volume_cap", "dead_volume_rod", "leakage", "coulomb_friction",
        "viscous_friction"))
    values = np.array([5.03e-05, 6.37e-05, 7.92e-14, 379.9, 2656.6,
                       4.36e-05, 6.05e-05, 9.33e-14, 306.4, 2161.1])
    sd = np.array([1.57e-06, 6.29e-07, 2.25e-15, 3.32, 86.0,
                   2.22e-06, 7.19e-07, 7.51e-16, 2.38, 123.0])
    corr = np.eye(10)
    for (i, j), c in {(1, 2): 0.37, (3, 4): -0.45, (5, 6): -0.80, (5, 7): 0.37,
                      (6, 7): -0.39, (8, 9): -0.58, (3, 8): -0.27}.items():
        corr[i, j] = corr[j, i] = c
    assert np.all(np.linalg.eigvalsh(corr) > 0)
    cov = Covariance.from_identification(_identification(tmp_path, names, values, sd, corr))
    n = 4000
    _, X = design({}, n=n, seed=1, covariance=cov)
    assert np.all((X >= cov.lower) & (X <= cov.upper))
    assert np.all(np.abs(X.mean(axis=0) - values) < 4 * sd / np.sqrt(n))
    assert np.allclose(X.std(axis=0), sd, rtol=0.05)
    assert np.allclose(np.corrcoef(X.T), corr, atol=0.06)


def _serial(model, names, row):
    """The same run by ``redyn.simulate``, as the sweep defines it."""
    v = dict(zip(names, map(float, row)))
    exp = model.mechanism.experiment
    q0 = np.array(exp.initial_q)
    q0[0] = v.pop("q0.theta1", q0[0]) if "q0.theta1" in v else q0[0]
    a = v.pop("a")
    inputs = {"lift": f"-({a!r}*sin(pi*t/3) + 3.8)"}
    return redyn.simulate(model, inputs, DURATION, initial_q=q0, parameters=v)


def test_sweep_in_process_equals_simulate_and_records_failures(model):
    params = {"lift.coulomb_friction": [2e3, 4e3], "a": "uniform(0.3, 0.6)",
              "bulk_modulus": [1.2e9, -1.0]}           # a negative modulus: invalid
    r = sweep(model, params, INPUTS, n=1, seed=5, duration=DURATION, workers=0,
              series=True)
    assert len(r) == 4 and list(r["run"]) == [0, 1, 2, 3]
    assert list(r.status) == ["ok", "error", "ok", "error"]
    assert "bulk_modulus" in r["message"][1] and np.isnan(r["t_end"][1])
    for i in (0, 2):
        ref = _serial(model, r.variables, [r[v][i] for v in r.variables])
        np.testing.assert_array_equal(r.d[i], ref.d)
        assert r["peak_p_cap_lift"][i] == ref.p_cap[:, 0].max()
    with pytest.raises(redyn.InputError, match="unknown parameter 'b'"):
        sweep(model, {"b": [1.0]}, duration=DURATION, workers=0)


def test_sweep_on_a_local_cluster_equals_serial_simulate(model, cluster):
    from distributed import Client

    with Client(cluster) as client:
        addresses = list(client.scheduler_info()["workers"])
        quiet = client.run(lambda: __import__("dask").config.get(
            "distributed.worker.profile.enabled"))
    assert len(addresses) == 2 and all(a.startswith("tcp://127.0.0.1:") for a in addresses)
    assert list(quiet.values()) == [False, False]          # engine.QUIET on the workers
    assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
    params = {"lift.coulomb_friction": "1e3:5e3:2", "supply_pressure": "normal(2e7, 1e6)",
              "a": "0.45, 0.55", "q0.theta1": [-0.18]}
    r = sweep(model, params, INPUTS, n=2, seed=1, duration=DURATION, series=True,
              scheduler=cluster.scheduler_address, batch_size=2)
    assert len(r) == 8 and r.stats["workers"] == 2 and r.failed == 0
    for i in range(len(r)):
        ref = _serial(model, r.variables, [r[v][i] for v in r.variables])
        np.testing.assert_array_equal(r.d[i], ref.d)
        assert r["peak_p_rod_horizontal"][i] == ref.p_rod[:, 1].max()
    again = sweep(model, params, INPUTS, n=2, seed=1, duration=DURATION, series=True,
                  scheduler=cluster.scheduler_address, batch_size=3)
    for k in r.columns:
        assert list(again[k]) == list(r[k]) or np.array_equal(again[k], r[k], equal_nan=True)


def test_a_worker_killed_mid_sweep_leaves_every_run_once(model, cluster):
    from distributed import Client

    with Client(cluster) as client:
        pids = client.run(os.getpid)
    killed = []

    def kill_one(fraction):
        if not killed:
            killed.append(next(iter(pids.values())))
            os.kill(killed[0], signal.SIGKILL)

    params = {"lift.coulomb_friction": "1e3:5e3:12"}
    r = sweep(model, params, duration=1.0, scheduler=cluster.scheduler_address,
              batch_size=1, progress=kill_one, metrics=["peak_pressure"])
    assert killed and list(r["run"]) == list(range(12))
    assert r.failed == 0, list(r["message"])
    serial = sweep(model, params, duration=1.0, workers=0, metrics=["peak_pressure"])
    np.testing.assert_array_equal(r["peak_p_cap_lift"], serial["peak_p_cap_lift"])


def test_cli_sweep_writes_table_and_figures(tmp_path, capsys):
    out = tmp_path / "s"
    code = main(["sweep", MODEL, "--param", "lift.coulomb_friction=2e3,4e3", "--param",
                 "horizontal.coulomb_friction=1e3:3e3:2", "--duration", "1", "--workers",
                 "0", "--out", str(out), "--heatmap", "max_error_lift"])
    assert code == 0, capsys.readouterr().err
    text = (out / "sweep.csv").read_text()
    assert "# redyn sweep of: forging_manipulator" in text
    assert "lift.coulomb_friction [N]" in text and "max_error_lift [m]" in text
    assert len([x for x in text.splitlines() if not x.startswith("#")]) == 5
    for f in ("histograms.png", "heatmap_max_error_lift.png"):
        assert (out / f).exists()
    _parquet_equals_csv(out, text)
    code = main(["sweep", MODEL, "--param", "nope=1:2:2", "--workers", "0", "--out",
                 str(tmp_path / "x")])
    assert code == 2 and "unknown parameter 'nope'" in capsys.readouterr().err


def _parquet_equals_csv(out, text):
    """The Parquet table holds the CSV's columns, values, units and metadata."""
    pq = pytest.importorskip("pyarrow.parquet")
    table = pq.read_table(out / "sweep.parquet")
    meta = {k.decode(): v.decode() for k, v in table.schema.metadata.items()}
    assert meta["unit:lift.coulomb_friction"] == "N" and meta["unit:max_error_lift"] == "m"
    rows = [x.split(",") for x in text.splitlines() if not x.startswith("#")]
    header = [h.split(" [")[0] for h in rows[0]]
    assert table.column_names == header and table.num_rows == len(rows) - 1
    for j, name in enumerate(header):
        col = table.column(name).to_pylist()
        for i, cell in enumerate(r[j] for r in rows[1:]):
            if name in ("status", "message"):
                assert col[i] == cell
            elif cell == "nan":                 # a metric a run does not define
                assert np.isnan(col[i])
            else:
                assert float(cell) == pytest.approx(col[i], rel=1e-11, abs=0.0)
    for line in (x for x in text.splitlines() if x.startswith("# ")):
        key, value = line[2:].split(": ", 1)
        assert meta[key] == value
