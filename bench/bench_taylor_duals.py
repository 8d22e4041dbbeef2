"""Benchmark: the multipliers of second-order leaves, all pieces of a leaf together against one by one.

Runs the error-bound refinement (:func:`verify.epsilon.certify_epsilon`, second-order rule) on each
case; every time a proposal computes its pieces' multipliers (``_group_bounds``: the pieces of a leaf
share one set of inverted vertex systems, kept across leaves), the same pieces are also computed
one by one by :func:`verify.epsilon.taylor.piece_bound`, sharing one fresh cache per call (as the
method before 2026-12-20 shared one per leaf), in the same process and minute. Prints the seconds of each, their ratio, how many
pieces' multipliers differ (another optimal vertex: both are valid, the kernel evaluates what is
written) and the largest relative difference of their bounds.

Usage::

    .venv/bin/python bench/bench_taylor_duals.py [--cases quad1d_32 arm2_tau2] [--seconds 20]

Timings are wall-clock on a machine that may be shared. Not a test.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import verify.epsilon.taylor as taylor  # noqa: E402
from verify.epsilon import certify_epsilon  # noqa: E402
from verify.model import load_model  # noqa: E402
from verify.network import load_network  # noqa: E402

CASES = {
    "quad1d_5": ("quad1d", None, ROOT / "models" / "quad1d" / "network.json"),
    "quad1d_32": ("quad1d", None, ROOT / "bench" / "networks" / "quad1d_3-32-1.json"),
    "arm2_tau2": ("arm2", 1, ROOT / "models" / "arm2" / "network_tau2.json"),
}


def run(case: str, seconds: float) -> dict[str, Any]:
    name, j, path = CASES[case]
    model = load_model(name)
    if j is not None:
        model = model.for_input(j)
    net = load_network(path)
    st = {"pieces": 0, "differ": 0, "rel": 0.0, "together": 0.0, "one_by_one": 0.0}
    together = taylor._group_bounds

    def both(cols: Any, r: Any, cache: Any) -> Any:
        t = time.perf_counter()
        new = together(cols, r, cache)
        st["together"] += time.perf_counter() - t
        t = time.perf_counter()
        leaf_cache = taylor.VertexCache()
        old = [taylor.piece_bound(c0, c, rows, r, leaf_cache) for c0, c, rows in cols]
        st["one_by_one"] += time.perf_counter() - t
        for (vn, yn), (vo, yo) in zip(new, old):
            st["pieces"] += 1
            st["differ"] += yn != yo
            st["rel"] = max(st["rel"], abs(vn - vo) / max(abs(vo), 1e-300))
        return new

    taylor._group_bounds = both
    try:
        res = certify_epsilon(model, net, time_limit=seconds)
    finally:
        taylor._group_bounds = together
    st.update(case=case, leaves=res.leaves, epsilon=res.epsilon, status=res.status)
    return st


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=["quad1d_32", "arm2_tau2"], choices=sorted(CASES))
    ap.add_argument("--seconds", type=float, default=20.0, help="the refinement's time limit per case")
    a = ap.parse_args()
    print("| case | leaves | pieces x signs | one by one s | together s | ratio | multipliers differing | max rel. bound diff |")
    print("|---|---|---|---|---|---|---|---|")
    for case in a.cases:
        s = run(case, a.seconds)
        print(f"| {s['case']} | {s['leaves']} | {s['pieces']} | {s['one_by_one']:.2f} | {s['together']:.2f} | "
              f"{s['one_by_one'] / max(s['together'], 1e-9):.2f} | {s['differ']} | {s['rel']:.1e} |", flush=True)


if __name__ == "__main__":
    main()
