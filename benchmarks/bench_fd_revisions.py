"""The generated C forward dynamics of one machine at two revisions of redyn, in one binary.

A change to the closed form (the engine, CSE, the 3-D terms) is measured here without the
noise between runs: ``model._fd`` of this tree and of a git revision (``git archive`` into
a temporary directory, loaded by a child Python with that tree's sources) are generated
as C (``casadi.CodeGenerator``, renamed), compiled into one harness (gcc -O2) and called in
interleaved rounds (alternating which goes first) on the same K states (cylinder lengths inside both strokes, q̇ of both
signs); the figure is the median per call of each, and their ratio. The two q̈ are
compared on the states first (max |Δq̈| / max(1, max |q̈|)). The planar machines'
generated C is compared byte by byte as well (an engine change for 3-D must leave it).

Measured 2026-12-24 (2 cores shared by 8 agents), this tree (branch eq3d) against 66695ff:
slewing excavator 1796 against 1897 instructions, 1.062x, 1.080x and 1.097x in three runs
(q̈ agree to 3.4e-16); after merging main (its 3-D body arguments), 1807 against main's 1892,
1.048x and 1.050x. The excavator and the forging manipulator: byte-identical C, 0.88x to
1.03x — the noise of this machine, larger than the slewing gain.

    python benchmarks/bench_fd_revisions.py --model slewing_excavator --against main
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
sys.path.insert(1, str(ROOT / "tests"))
from _timing import fmt_time  # noqa: E402

# the child: the C of model._fd (renamed) and q̈ at the given states, as JSON
CHILD = r"""
import json, sys, casadi as ca, numpy as np, redyn
name, prefix, states = sys.argv[1], sys.argv[2], json.load(open(sys.argv[3]))
m = redyn.load_model(name)
fd = m._fd
f = ca.Function(prefix, fd.sx_in(), fd.call(fd.sx_in()))
cg = ca.CodeGenerator(prefix + ".c", {"casadi_real": "double", "prefix": prefix + "_"})
cg.add(f)
plain = ca.CodeGenerator("fd.c", {"casadi_real": "double"})
plain.add(fd)
q = [np.array(m._fd(*s)).ravel().tolist() for s in states]
print(json.dumps({"c": cg.dump(), "plain": plain.dump(), "n": fd.n_instructions(), "qdd": q}))
"""

HARNESS = r"""
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
typedef long long casadi_int;
#define DECL(P) int P(const double** arg, double** res, casadi_int* iw, double* w, int mem);
DECL(A) DECL(B)
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t);
                          return t.tv_sec + 1e-9 * t.tv_nsec; }
int main(int argc, char** argv) {
  int K = NK, n = NQ, m = NF, calls = atoi(argv[1]), rounds = atoi(argv[2]);
  static const double X[NK][NQ + NQ + NF] = { STATES };
  double out[NQ], w[100000]; casadi_int iw[1000]; double sink = 0;
  for (int r = 0; r < rounds; r++) {
    for (int k = 0; k < 2; k++) {
      int which = (r + k) % 2;                 /* alternate which goes first */
      double t0 = now();
      for (int c = 0; c < calls; c++) {
        const double* x = X[c % K];
        const double* arg[3] = {x, x + n, x + 2 * n}; double* res[1] = {out};
        if (which == 0) A(arg, res, iw, w, 0); else B(arg, res, iw, w, 0);
        sink += out[0];
      }
      printf("%d %.6e\n", which, (now() - t0) / calls);
    }
  }
  fprintf(stderr, "%g\n", sink);
  return 0;
}
"""


def _states(name: str, k: int):
    import redyn
    from sampling import in_stroke
    m = redyn.load_model(name)
    rng = np.random.default_rng(3)
    out, qs = [], in_stroke(m, rng)
    while len(out) < k:
        q = next(qs)
        qd = rng.uniform(-1.0, 1.0, m.n) * (2.0 if m.mechanism.slew is not None else 0.5)
        f = rng.uniform(-3e5, 3e5, m.n_act)
        out.append((q.tolist(), qd.tolist(), f.tolist()))
    return m, out


def _generate(src: Path, name: str, prefix: str, states_file: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(src)}
    proc = subprocess.run([sys.executable, "-c", CHILD, name, prefix, str(states_file)],
                          env=env, capture_output=True, text=True, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", default="slewing_excavator")
    ap.add_argument("--against", default="main", help="git revision to compare with")
    ap.add_argument("--calls", type=int, default=200000)
    ap.add_argument("--rounds", type=int, default=9)
    args = ap.parse_args(argv)
    model, states = _states(args.model, 64)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        old = tmp / "old"
        old.mkdir()
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", args.against, "src"],
                                 capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(old)], input=archive, check=True)
        (tmp / "states.json").write_text(json.dumps(states))
        new_fd = _generate(ROOT / "src", args.model, "A", tmp / "states.json")
        old_fd = _generate(old / "src", args.model, "B", tmp / "states.json")
        a, b = np.array(new_fd["qdd"]), np.array(old_fd["qdd"])
        err = float(np.max(np.abs(a - b)) / max(1.0, np.max(np.abs(b))))
        rows = ",\n".join("{" + ", ".join(repr(float(v)) for v in q + qd + f) + "}"
                          for q, qd, f in states)
        main_c = (HARNESS.replace("NK", str(len(states))).replace("NQ", str(model.n))
                  .replace("NF", str(model.n_act)).replace("STATES", rows))
        (tmp / "a.c").write_text(new_fd["c"])
        (tmp / "b.c").write_text(old_fd["c"])
        (tmp / "main.c").write_text(main_c)
        exe = tmp / "fd"
        subprocess.run(["gcc", "-O2", "-o", str(exe), str(tmp / "main.c"), str(tmp / "a.c"),
                        str(tmp / "b.c"), "-lm"], check=True, capture_output=True)
        out = subprocess.run([str(exe), str(args.calls), str(args.rounds)], check=True,
                             capture_output=True, text=True).stdout.split("\n")
    times = {0: [], 1: []}
    for line in filter(None, out):
        which, t = line.split()
        times[int(which)].append(float(t))
    t_new, t_old = (float(np.median(times[k])) for k in (0, 1))
    print(f"{args.model}: this tree {new_fd['n']} instructions, {fmt_time(t_new)} per call; "
          f"{args.against} {old_fd['n']} instructions, {fmt_time(t_old)} per call "
          f"(medians of {args.rounds} interleaved rounds of {args.calls} calls, gcc -O2)")
    print(f"speed-up {t_old / t_new:.3f}x; q̈ agree to {err:.1e} (relative)")
    same = (hashlib.sha256(new_fd["plain"].encode()).digest()
            == hashlib.sha256(old_fd["plain"].encode()).digest())
    print("generated C of model._fd: " + ("byte-identical" if same else "differs"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
