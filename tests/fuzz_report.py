"""Counts of the fuzz suite's outcomes, per family and class (issue 23, point 7).

    PYTHONPATH=src python tests/fuzz_report.py            # the CI sample
    REDYN_FUZZ=long PYTHONPATH=src python tests/fuzz_report.py   # every case
    ... fuzz_report.py --list                              # and each bad case
    ... fuzz_report.py --family toggles --family ...       # only these families

Prints one row per family: how many cases were clean located errors, correct successes,
and each kind of bad outcome (see ``fuzz_harness``), with the owner branch of the bad
ones; exit 1 when a case without an owner is bad.
"""

from __future__ import annotations

import sys
import time
from collections import Counter, defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from fuzz_families import families  # noqa: E402
from fuzz_harness import BAD, CLASSES, LONG, run_case, sample  # noqa: E402

PER_FAMILY = 3


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    chosen = [argv[i + 1] for i, a in enumerate(argv[:-1]) if a == "--family"]
    cases = [c for c in sample(families(), PER_FAMILY) if not chosen or c.family in chosen]
    counts: dict[str, Counter] = defaultdict(Counter)
    bad, start = [], time.perf_counter()
    for case in cases:
        t = time.perf_counter()
        kind, out = run_case(case)
        counts[case.family][kind] += 1
        if kind in BAD:
            bad.append((case, kind, out, time.perf_counter() - t))
    width = max(len(f) for f in counts) + 2
    print(f"fuzz cases ({'long' if LONG else 'CI sample'}), {len(cases)} in "
          f"{time.perf_counter() - start:.0f} s")
    print("family".ljust(width) + "".join(c.rjust(11) for c in CLASSES))
    total = Counter()
    for family, c in counts.items():
        total.update(c)
        print(family.ljust(width) + "".join(str(c[k]).rjust(11) for k in CLASSES))
    print("total".ljust(width) + "".join(str(total[k]).rjust(11) for k in CLASSES))
    owners = Counter(case.owner or "core" for case, *_ in bad)
    if bad:
        print("bad by owner: " + ", ".join(f"{o} {n}" for o, n in sorted(owners.items())))
    if "--list" in argv:
        for case, kind, out, seconds in bad:
            print(f"  [{kind}] {case.id} ({case.owner or 'core'}, {seconds:.1f} s): "
                  f"{out.text.strip().splitlines()[-1][:160] if out.text.strip() else ''}")
    return 1 if owners.get("core") else 0


if __name__ == "__main__":
    raise SystemExit(main())
