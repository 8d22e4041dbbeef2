"""Run every controller on both paper cases and write ``reports/simulations.json`` (a list of
``verify simulate --json`` outputs), which ``verify report`` picks up for its controller section
(Fig. CompareControllers and the timing table).

    .venv/bin/python bench/simulations.py [--out reports/simulations.json]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
from pathlib import Path

from verify.cli import main

ROOT = Path(__file__).resolve().parent.parent


def run_all() -> list[dict]:
    runs = []
    for case in (1, 2):
        for ctrl in ("clf", "erg", "fmpc", "qmpc"):
            buf = io.StringIO()
            with contextlib.redirect_stdout(buf):
                rc = main(["simulate", "quad1d", "--controller", ctrl, "--case", str(case), "--json"])
            out = json.loads(buf.getvalue())
            out.setdefault("controller", ctrl)
            out.setdefault("case", case)
            out["exit_code"] = rc
            runs.append(out)
            print(f"case {case} {ctrl}: exit {rc}, applicable {out.get('applicable', True)}, "
                  f"constraint_ok {out.get('constraint_ok')}, converged {out.get('converged')}, "
                  f"mean {out.get('compute_ms', {}).get('mean')}")
    return runs


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "reports" / "simulations.json")
    args = ap.parse_args()
    runs = run_all()
    args.out.write_text(json.dumps(runs, indent=1) + "\n")
    print(f"wrote {args.out}")
