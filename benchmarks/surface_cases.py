"""The cases of issues 23 and 22 on sweeps, design, drawings and comparisons, run as a user
runs them (``python -m redyn ...`` in a fresh process, each with a time limit), counted by
outcome. Run from the root of a tree, with that tree's sources:

    PYTHONPATH=src .venv/bin/python benchmarks/surface_cases.py [--timeout S] [--only WORD]

A case expects a refusal (exit 2, one line, no traceback, within the time limit) or a
quiet success (exit 0, no solver warning, no non-finite number printed); the outcome is one
of clean, traceback, hang, accepted (garbage taken), noisy (a solver warning or a
non-finite number on success), failed (a success case that did not succeed). Local
servers on 127.0.0.1 only: an HTTP server and a Dask scheduler without workers.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HEADER = ("parameter,unit,nominal,identified,std_error,relative_std_error_percent,"
          "change_percent,lower,upper,determined,identifiable")
ROW = "lift.coulomb_friction,N,3000.0,3000.0,150.0,5.0,0.0,0.0,30000.0,true,true"
ROW2 = "lift.viscous_friction,N s/m,20000.0,20000.0,2000.0,10.0,0.0,0.0,2e6,true,false"


def _files(d: Path) -> dict[str, str]:
    """The damaged inputs, written into d."""
    out = {}

    def table(name, rows, header=HEADER):
        (d / name).write_text("\n".join([header] + rows) + "\n")
        out[name] = str(d / name)
    table("good.csv", [ROW, ROW2])
    table("alien.csv", [ROW.replace("lift.coulomb_friction", "arm.mass")])
    for name, rows in {
            "id_nan.csv": [ROW.replace("3000.0,3000.0", "3000.0,nan"), ROW2],
            "id_inf.csv": [ROW.replace("3000.0,3000.0", "3000.0,inf"), ROW2],
            "sd_nan.csv": [ROW.replace(",150.0,", ",nan,"), ROW2],
            "sd_inf.csv": [ROW.replace(",150.0,5.0", ",inf,inf"), ROW2],
            "sd_neg.csv": [ROW.replace(",150.0,", ",-1,"), ROW2],
            "sd_huge.csv": [ROW.replace(",150.0,", ",1e300,"), ROW2],
            "twice.csv": [ROW, ROW, ROW2],
            "maybe.csv": [ROW.replace("true,true", "maybe,true"), ROW2],
            "short.csv": [ROW.rsplit(",", 2)[0], ROW2]}.items():
        table(name, rows)
    table("nostd.csv", [ROW, ROW2], HEADER.replace("std_error,rel", "sd,rel"))
    (d / "garbage.csv").write_bytes(bytes(range(256)) * 8)
    out["garbage.csv"] = str(d / "garbage.csv")
    cols = "t [s], q_theta1 [rad], q_theta2 [rad]"
    rows = [f"{0.1 * i:.1f}, 0.349, -1.5708" for i in range(11)]
    for name, cell in (("run_nan.csv", "nan"), ("run_inf.csv", "inf")):
        bad = rows.copy()
        bad[5] = f"0.5, {cell}, -1.5708"
        (d / name).write_text("\n".join([cols] + bad) + "\n")
        out[name] = str(d / name)
    (d / "run.csv").write_text("\n".join([cols] + rows) + "\n")
    out["run.csv"] = str(d / "run.csv")
    big = [f"{0.1 * i:.1f}e300, 0.349, -1.5708" for i in range(1, 11)]
    (d / "run_1e300.csv").write_text("\n".join([cols, "0, 0.349, -1.5708"] + big) + "\n")
    out["run_1e300.csv"] = str(d / "run_1e300.csv")
    return out


def cases(f: dict[str, str], http_port: int, bare: str) -> list[tuple[str, str, list[str]]]:
    """(name, expected "refuse" or "succeed", argv) of every case."""
    sw = ["sweep", "--workers", "0"]
    cmp = ["compare-identifications", f"a={f['good.csv']}"]
    an = ["animate", "--model", "luffing_boom"]
    out = [
        ("design --duration 1e6", "refuse", ["design-experiment", "--duration", "1e6"]),
        ("design --sample-period 1e-9", "refuse",
         ["design-experiment", "--sample-period", "1e-9", "--segment", "0.5"]),
        ("design --levels 10000", "refuse", ["design-experiment", "--levels", "10000"]),
        ("design --seed -1", "refuse", ["design-experiment", "--duration", "1", "--seed", "-1"]),
        ("design --voltage 1e-9", "refuse",
         ["design-experiment", "--duration", "1", "--voltage", "1e-9"]),
        ("sweep --n 1e7", "refuse", ["sweep", "--n", "10000000", "--param",
                                     "lift.coulomb_friction=uniform(1e3,2e3)"]),
        ("sweep 1e7-point grid", "refuse", ["sweep", "--param",
                                            "lift.coulomb_friction=1:2:10000000"]),
        ("sweep 1e4 x 1e4 grid", "refuse",
         ["sweep", "--param", "lift.coulomb_friction=1:2:10000",
          "--param", "lift.viscous_friction=1:2:10000"]),
        ("sweep bulk_modulus = 1e30 (per-run limit)", "succeed",
         sw + ["--param", "bulk_modulus=1.2e9,1e30", "--duration", "12",
               "--run-time-limit", "20", "--reference", "none"]),
        ("sweep --scheduler 'garbage address'", "refuse",
         ["sweep", "--scheduler", "garbage address"]),
        ("sweep --scheduler http://127.0.0.1:1", "refuse",
         ["sweep", "--scheduler", "http://127.0.0.1:1"]),
        ("sweep --scheduler an HTTP port", "refuse",
         ["sweep", "--scheduler", f"tcp://127.0.0.1:{http_port}"]),
        ("sweep --scheduler without workers", "refuse", ["sweep", "--scheduler", bare]),
        ("sweep --heatmap bogus", "refuse",
         sw + ["--heatmap", "bogus", "--param", "lift.coulomb_friction=1e3:2e3:2",
               "--param", "lift.viscous_friction=1e4:2e4:2", "--duration", "1"]),
    ]
    for name in ("id_nan", "id_inf", "sd_nan", "sd_inf", "sd_neg", "sd_huge", "nostd",
                 "twice"):
        out.append((f"compare-identifications {name}", "refuse",
                    cmp + [f"b={f[name + '.csv']}"]))
    out += [("compare-identifications a label twice", "refuse", cmp + [f"a={f['good.csv']}"]),
            ("compare-identifications another model", "refuse", cmp + [f"b={f['alien.csv']}"])]
    for name in ("maybe", "short", "twice", "garbage"):
        out.append((f"sweep --from-identification {name}", "refuse",
                    sw + ["--n", "2", "--duration", "1", "--from-identification",
                          f[name + ".csv"]]))
    out += [("animate a nan cell", "refuse", an + [f["run_nan.csv"]]),
            ("animate an inf cell", "refuse", an + [f["run_inf.csv"]]),
            ("animate --fps inf", "refuse", an + [f["run.csv"], "--fps", "inf"]),
            ("animate --speed 1e-300", "refuse", an + [f["run.csv"], "--speed", "1e-300"]),
            ("animate times x 1e300", "refuse", an + [f["run_1e300.csv"]]),
            ("animate --fps 1e6", "refuse", an + [f["run.csv"], "--fps", "1e6"]),
            ("animate --speed 1e-6", "refuse", an + [f["run.csv"], "--speed", "1e-6"]),
            ("animate --speed inf", "refuse", an + [f["run.csv"], "--speed", "inf"]),
            ("workspace --ground nan", "refuse", ["model", "workspace", "excavator",
                                                  "--ground", "nan"]),
            ("workspace --ground 1e300", "refuse", ["model", "workspace", "excavator",
                                                    "--ground", "1e300"]),
            ("design-experiment succeeds quietly", "succeed", ["design-experiment"]),
            ("design-experiment a file with initial_pressures", "succeed",
             ["design-experiment", "tests/data/crane_circuit.toml"])]
    for m in ("forging_manipulator", "excavator", "excavator_arm", "wheel_loader",
              "luffing_boom", "tests/data/crane_circuit.toml", "tests/data/slider_machine.toml"):
        out.append((f"design at its defaults: {m}", "design", ["design-experiment", m]))
    return out


def run_case(argv, out_dir: Path, timeout: float):
    """(rc or None on timeout, stdout, stderr, seconds)."""
    needs_out = argv[0] in ("design-experiment", "sweep", "compare-identifications")
    target = (["--out", str(out_dir)] if needs_out else
              ["--out", str(out_dir / ("w.png" if argv[0] == "model" else "a.gif"))])
    start = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, "-m", "redyn", *argv, *target],
                           capture_output=True, text=True, timeout=timeout)
        return p.returncode, p.stdout, p.stderr, time.perf_counter() - start
    except subprocess.TimeoutExpired as exc:
        return None, exc.stdout or "", exc.stderr or "", time.perf_counter() - start


def outcome(expect, rc, stdout, stderr) -> str:
    stdout = stdout.decode() if isinstance(stdout, bytes) else stdout
    stderr = stderr.decode() if isinstance(stderr, bytes) else stderr
    if rc is None:
        return "hang"
    if "Traceback" in stderr or rc == 1:
        return "traceback"
    if expect == "refuse":
        return "clean" if rc == 2 else "accepted"
    if expect == "design":
        return "found" if rc == 0 else "refused"
    if rc != 0:
        return "failed"
    noisy = re.search(r"CasADi|NaN detected|(?<![\w.])-?(inf|nan)(?![\w])", stdout + stderr)
    return "noisy" if noisy else "clean"


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--timeout", type=float, default=120.0)
    ap.add_argument("--only", default="")
    args = ap.parse_args()
    import http.server
    import threading

    http_server = http.server.HTTPServer(("127.0.0.1", 0), http.server.BaseHTTPRequestHandler)
    threading.Thread(target=http_server.serve_forever, daemon=True).start()
    from distributed import LocalCluster

    counts: dict[str, int] = {}
    with tempfile.TemporaryDirectory() as tmp, LocalCluster(
            n_workers=0, host="127.0.0.1", dashboard_address=None) as bare:
        f = _files(Path(tmp))
        for i, (name, expect, argv) in enumerate(cases(f, http_server.server_port,
                                                      bare.scheduler_address)):
            if args.only and args.only not in name:
                continue
            rc, so, se, sec = run_case(argv, Path(tmp) / f"o{i}", args.timeout)
            got = outcome(expect, rc, so, se)
            counts[got] = counts.get(got, 0) + 1
            last = ((se.decode() if isinstance(se, bytes) else se) or "").strip().splitlines()
            note = re.sub(r"\s+", " ", last[-1])[:150] if last else ""
            print(f"{got:9s} {sec:6.1f} s  {name}: {note}", flush=True)
    http_server.shutdown()
    print("counts: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONWARNINGS", "ignore")
    sys.exit(main())
