"""Print the capability matrix (tests/matrix_cells.py) as a Markdown table: every machine
× every capability, each cell ok / refused (why) / broken (what). Run from the project:

    PYTHONPATH=src:tests python tests/matrix_table.py [--machines a,b] [--capabilities x,y]
"""

from __future__ import annotations

import argparse
import datetime
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

import matrix_cells as mc  # noqa: E402

MARK = {"ok": "ok", "refused": "refused", "broken": "**broken**"}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--machines", help="comma-separated (default: all)")
    p.add_argument("--capabilities", help="comma-separated (default: all)")
    p.add_argument("--notes", action="store_true", help="list every refusal and breakage")
    a = p.parse_args(argv)
    names = a.machines.split(",") if a.machines else mc.machines()
    caps = a.capabilities.split(",") if a.capabilities else list(mc.CELLS)
    rows, notes, count = [], [], {"ok": 0, "refused": 0, "broken": 0}
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            cells = []
            for cap in caps:
                status, why = mc.run_cell(name, cap, Path(tmp) / name / cap.replace(" ", "_"))
                count[status] += 1
                cells.append(MARK[status])
                if status != "ok":
                    notes.append(f"- {name} / {cap}: {status}: {why}")
                print(f"{name:22s} {cap:26s} {status:8s} {why[:110]}", file=sys.stderr)
            rows.append(f"| {name} | " + " | ".join(cells) + " |")
    print(f"Capability matrix, {datetime.date.today()}: {count['ok']} ok, "
          f"{count['refused']} refused, {count['broken']} broken of "
          f"{sum(count.values())} cells.\n")
    print("| machine | " + " | ".join(caps) + " |")
    print("|---|" + "---|" * len(caps))
    print("\n".join(rows))
    if a.notes:
        print("\n" + "\n".join(notes))
    return 0


if __name__ == "__main__":
    sys.exit(main())
