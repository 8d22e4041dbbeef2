"""Benchmark: the direct baseline (rigorous branch and bound on phi_u, no network) against ray casting.

For a model and gain (default Quad1D with ``paper_clf``): the ray-cast limit (an upper estimate of
the exact-constraint level), then :func:`verify.direct.direct_level` at each requested relative
tolerance: certified level (proven), refuted level (proven counterexample), ratio certified /
ray-cast, boxes, leaves, seconds; and the replay of the tree (:func:`verify.direct.replay_direct_tree`).

Usage::

    .venv/bin/python bench/bench_direct.py [--model quad1d] [--gain paper_clf]
        [--tol 1e-2 1e-3] [--method best_first] [--directions 4096] [--no-replay] [--json out.json]

Timings are wall-clock on a shared machine: noisy. Not a test.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from verify.direct import direct_level, ray_cast_limit, replay_direct_tree
from verify.gains import load_gain
from verify.model import load_model


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--model", default="quad1d")
    ap.add_argument("--config", default=None)
    ap.add_argument("--gain", default="paper_clf")
    ap.add_argument("--tol", type=float, nargs="+", default=[1e-2, 1e-3])
    ap.add_argument("--method", choices=["best_first", "bisection"], nargs="+", default=["best_first"])
    ap.add_argument("--directions", type=int, default=4096)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-replay", action="store_true")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)

    model = load_model(args.model, config=args.config)
    assert model.folder is not None
    gain = load_gain(model.folder, args.gain, model.A, model.B)
    ray = ray_cast_limit(model, gain, directions=args.directions, seed=args.seed)
    print(f"{model.name}, gain {gain.name}, u_bar {model.u_bar}")
    print(f"  ray cast: limit {ray.limit:.10g} (sampled {ray.sampled_limit:.10g}, {ray.directions} directions, "
          f"{ray.crossings} crossing, refined), {ray.seconds:.2f} s")
    rows: list[dict[str, Any]] = []
    for method in args.method:
        for tol in args.tol:
            res = direct_level(model, gain, rel_tol=tol, method=method, ray=ray)
            row = {"method": method, "rel_tol": tol, "certified": res.certified_level, "refuted": res.refuted_level,
                   "ray_cast": ray.limit, "ratio": res.ratio, "gap": res.rel_gap, "converged": res.converged,
                   "boxes": res.boxes, "leaves": res.leaves, "seconds": res.seconds,
                   "inside_leaves": res.leaf_kinds.count("inside")}
            print(f"  {method} rel_tol {tol:g}: certified {res.certified_level:.10g}, refuted {res.refuted_level:.10g}, "
                  f"ratio to ray cast {res.ratio:.6f}, gap {res.rel_gap:.2e}, {res.boxes} boxes, {res.leaves} leaves, "
                  f"{row['seconds']:.2f} s (ray cast excluded)")
            if not args.no_replay:
                t = time.perf_counter()
                replay_direct_tree(model, gain, res.certified_level, res.root_lower, res.root_upper, res.tree,
                                  res.leaf_kinds)
                row["replay_seconds"] = time.perf_counter() - t
                print(f"    replay of the tree: accepted, {row['replay_seconds']:.2f} s")
            rows.append(row)
    if args.json is not None:
        args.json.write_text(json.dumps({"model": model.name, "gain": gain.name, "ray_cast": ray.to_dict(),
                                         "runs": rows}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
