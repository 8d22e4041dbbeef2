"""Run every controller on both paper cases and write ``reports/simulations.json`` (a list of
``verify simulate --json`` outputs), which ``verify report`` picks up for its controller section
(Fig. CompareControllers and the timing table).

    .venv/bin/python bench/simulations.py [--out reports/simulations.json]

Every run goes through ``verify simulate``, which runs the trusted kernel on the certificate first.
A run that exits 1 (a certificate the kernel rejects, or inputs violating ``|u| <= u_bar``) or 2 stops
the script with exit 1 and a line naming the run; nothing is written. Not applicable (exit 3) is
recorded as such.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
from pathlib import Path

from verify.cli.app import main

ROOT = Path(__file__).resolve().parent.parent


class RunFailed(Exception):
    """A run that neither succeeded (exit 0) nor was not applicable (exit 3)."""


def run_all() -> list[dict]:
    runs = []
    for case in (1, 2):
        for ctrl in ("clf", "erg", "fmpc", "qmpc"):
            buf = io.StringIO()
            with contextlib.redirect_stdout(buf):
                rc = main(["simulate", "quad1d", "--controller", ctrl, "--case", str(case), "--json", "--trajectories"])
            if rc not in (0, 3):  # main has printed the reason on stderr
                raise RunFailed(f"case {case} {ctrl}: verify simulate exited {rc}")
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
    try:
        runs = run_all()
    except RunFailed as exc:
        sys.stderr.write(f"bench/simulations.py: {exc}; {args.out} not written\n")
        sys.exit(1)
    args.out.write_text(json.dumps(runs, indent=1) + "\n")
    print(f"wrote {args.out}")
