"""Benchmark: the tree-shaped stages on a local Dask cluster against the same run in process.

Cases (each one command, run in process and with ``--workers N``, its wall-clock time taken from
the outside, and the two certificates compared byte for byte):

``overhead``   Dask's cost per task (2,000 empty tasks, then 2,000 tasks of 1 ms) on N workers.
``quad1d``     ``verify certify quad1d --gain paper_clf`` (the shipped certificate; issue 14: at
               most 1 s more with ``--workers 2``).
``direct``     ``verify certify quad1d --method direct --rel-tol 1e-4`` (issue 14: speed-up >= 1.7).
``deep``       ``verify certify quad1d --network bench/networks/quad1d_3-32-32-1.json``, the slowest
               certification of issues 9-11 (issue 14: speed-up >= 1.7).
``check``      ``verify check CERT --jobs 1`` against ``--jobs N`` (the kernel's own process pool).

Usage::

    .venv/bin/python bench/bench_parallel.py [--cases overhead quad1d direct deep check]
        [--workers 2] [--check-cert proofs/arm2.json] [--json out.json]

Prints, per case, both times, the ratio (in process / parallel) and whether the outputs are
identical. Timings are wall-clock on a machine that may be shared: noisy. Not a test.
"""

from __future__ import annotations

import argparse
import filecmp
import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
VERIFY = str(ROOT / ".venv" / "bin" / "verify")


def _timed(cmd: list[str]) -> tuple[float, str, str]:
    t = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    dt = time.perf_counter() - t
    if p.returncode not in (0, 3):
        raise SystemExit(f"{' '.join(cmd)}: exit {p.returncode}: {p.stderr.strip()[-400:]}")
    return dt, p.stdout, p.stderr


def _stage_times(stdout: str) -> str:
    m = re.search(r"^time: .*$", stdout, re.M)
    return m.group(0) if m else ""


def certify_case(name: str, args: list[str], workers: int, tmp: Path) -> dict[str, Any]:
    a, b = tmp / f"{name}_local.json", tmp / f"{name}_workers.json"
    t_local, out_local, _ = _timed([VERIFY, "certify", *args, "--out", str(a)])
    t_par, out_par, err_par = _timed([VERIFY, "-v", "certify", *args, "--out", str(b), "--workers", str(workers)])
    tasks = re.findall(r"dask LocalCluster.*tasks in.*", err_par)
    row = {"case": name, "command": "verify certify " + " ".join(args), "in_process_s": t_local,
           f"workers_{workers}_s": t_par, "speedup": t_local / t_par, "extra_s": t_par - t_local,
           "identical": filecmp.cmp(a, b, shallow=False),
           "stages_in_process": _stage_times(out_local), "stages_workers": _stage_times(out_par),
           "tasks": tasks[-1] if tasks else "no cluster started"}
    print(f"{name}: in process {t_local:.2f} s, --workers {workers} {t_par:.2f} s, speed-up {t_local / t_par:.2f}, "
          f"extra {t_par - t_local:+.2f} s, certificates identical: {row['identical']}")
    print(f"  in process: {row['stages_in_process']}\n  workers:    {row['stages_workers']}\n  {row['tasks']}")
    return row


def overhead_case(workers: int) -> dict[str, Any]:
    from verify.parallel import DaskEngine, InProcess, Shared
    from bench._parallel_tasks import busy, ctx, empty

    with DaskEngine(workers=workers) as eng:
        eng.map(empty, Shared(ctx), [0], cost=None)  # start the cluster, warm the workers
        t = time.perf_counter()
        futures = eng.client.map(lambda x: x, range(2000), pure=False)  # one task per item
        eng.client.gather(futures)
        t_empty = time.perf_counter() - t
        items = list(range(2000))
        t = time.perf_counter()
        InProcess().map(busy, Shared(ctx), items)
        t_busy_local = time.perf_counter() - t
        t = time.perf_counter()
        eng.map(busy, Shared(ctx), items, cost=1e-3)
        t_busy = time.perf_counter() - t
    row = {"case": "overhead", "empty_task_ms": 1e3 * t_empty / 2000, "busy_in_process_s": t_busy_local,
           "busy_workers_s": t_busy, "busy_speedup": t_busy_local / t_busy}
    print(f"overhead: {row['empty_task_ms']:.2f} ms per empty task (2,000 tasks, {workers} workers); "
          f"2,000 items of 1 ms: in process {t_busy_local:.2f} s, on the workers {t_busy:.2f} s "
          f"(speed-up {t_local_div(t_busy_local, t_busy):.2f})")
    return row


def t_local_div(a: float, b: float) -> float:
    return a / b if b > 0 else float("inf")


def check_case(cert: str, workers: int) -> dict[str, Any]:
    t1, o1, _ = _timed([VERIFY, "check", cert, "--jobs", "1"])
    tn, on, _ = _timed([VERIFY, "check", cert, "--jobs", str(workers)])
    same = o1.splitlines()[0].split(" in ")[0] == on.splitlines()[0].split(" in ")[0]
    print(f"check {cert}: --jobs 1 {t1:.2f} s, --jobs {workers} {tn:.2f} s, speed-up {t1 / tn:.2f}, same verdict: {same}")
    return {"case": "check", "certificate": cert, "jobs_1_s": t1, f"jobs_{workers}_s": tn, "speedup": t1 / tn,
            "same_verdict": same}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", nargs="+", default=["overhead", "quad1d", "direct", "deep", "check"],
                    choices=["overhead", "quad1d", "direct", "deep", "check"])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--check-cert", default="proofs/arm2.json")
    ap.add_argument("--json", help="write the rows to this file")
    a = ap.parse_args()
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        for case in a.cases:
            if case == "overhead":
                rows.append(overhead_case(a.workers))
            elif case == "quad1d":
                rows.append(certify_case("quad1d", ["quad1d", "--gain", "paper_clf"], a.workers, tmp))
            elif case == "direct":
                rows.append(certify_case("direct", ["quad1d", "--method", "direct", "--rel-tol", "1e-4"], a.workers, tmp))
            elif case == "deep":
                rows.append(certify_case("deep", ["quad1d", "--network", "bench/networks/quad1d_3-32-32-1.json"], a.workers, tmp))
            elif case == "check":
                rows.append(check_case(a.check_cert, a.workers))
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
