"""Demo: the paper's grid estimate of epsilon beside the certified bound and its witness.

The paper estimates epsilon as the largest error on a uniform grid. That is a *lower* estimate of
sup |phi_u/u_scale - N| over the workspace, not a bound. For each shipped model with a network
this prints, for several grids, the grid estimate (endpoint grids, as ``linspace``, and
cell-centred grids, which contain no boundary point), next to the certified epsilon
(:func:`verify.epsilon.certify_epsilon`) and the witness. Where a grid falls below the witness
it shows the point the grid misses, and the grid (points per input, spacing) at which the grid point
nearest the witness first reaches 99 % of the witness value.

Usage::

    .venv/bin/python bench/demo_grid_epsilon.py [--models quad1d aircraft quad1d:paper] [--network MODEL=PATH]

A model whose network file does not exist is skipped with a message.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from verify.epsilon import certify_epsilon, grid_estimate, point_error  # noqa: E402
from verify.model import load_model  # noqa: E402
from verify.network import ReluNetwork, load_network  # noqa: E402

GRIDS = (3, 5, 9, 17, 33, 65)


def nearest_grid_point(x: np.ndarray, lo: np.ndarray, hi: np.ndarray, n: int, centred: bool) -> np.ndarray:
    """The point of the n-per-input grid nearest to x."""
    if centred:
        h = (hi - lo) / n
        k = np.clip(np.floor((x - lo) / h), 0, n - 1)
        return lo + (k + 0.5) * h
    h = (hi - lo) / (n - 1)
    return lo + np.clip(np.round((x - lo) / h), 0, n - 1) * h


def grid_needed(model: Any, net: ReluNetwork, witness: np.ndarray, value: float, centred: bool, limit: int = 1 << 20) -> int | None:
    """Smallest n (points per input) whose grid point nearest the witness reaches 0.99 * value
    (a sufficient condition for the grid estimate to reach it), by doubling then bisection."""
    lo, hi = (np.asarray(v, dtype=float) for v in model.workspace)

    def ok(n: int) -> bool:
        p = nearest_grid_point(witness, lo, hi, n, centred)
        err, _ = point_error(model, net, list(p))
        return float(err) >= 0.99 * value

    n = 1 if centred else 2
    while not ok(n):
        n *= 2
        if n > limit:
            return None
    a = max(1 if centred else 2, n // 2)
    while a < n:
        mid = (a + n) // 2
        if ok(mid):
            n = mid
        else:
            a = mid + 1
    return n


def demo(spec: str, network: str | None) -> None:
    name, _, config = spec.partition(":")
    model = load_model(name, config=config or None)
    path = Path(network) if network else model.network_path
    if not path.is_file():
        print(f"{spec}: no network at {path}: skipped (train one with `verify train {name}`)")
        return
    net = load_network(path)
    lo, hi = (np.asarray(v, dtype=float) for v in model.workspace)
    print(f"== {spec}: network {path.name} ({'-'.join(map(str, net.layer_sizes))}), workspace "
          + ", ".join(f"{n} in [{a:g}, {b:g}]" for n, a, b in zip(model.network_inputs, lo, hi)))
    res = certify_epsilon(model, net)
    w = np.array(res.witness)
    print(f"certified epsilon = {res.epsilon}   ({res.leaves} boxes, {res.seconds:.1f} s, {res.status})")
    print(f"witness           = {res.lower:.9g} at ({', '.join(f'{n}={v:.6g}' for n, v in zip(model.network_inputs, w))})")
    print(f"{'grid':>12} {'spacing':>9} {'endpoint grid':>14} {'/witness':>9} {'centred grid':>13} {'/witness':>9}")
    misses = {}
    for n in GRIDS:
        g = grid_estimate(model, net, n)
        c = grid_estimate(model, net, n, centred=True)
        print(f"{n:>5}^{len(lo)} pts {g.spacing:>9.4g} {g.value:>14.7g} {g.value / res.lower:>9.4f} {c.value:>13.7g} {c.value / res.lower:>9.4f}")
        for kind, est in (("endpoint", g), ("centred", c)):
            if est.value < 0.99 * res.lower and kind not in misses:
                misses[kind] = est
    if not misses:
        print("every grid reaches the witness within 1 % (the worst error sits on grid points of all these grids)")
    for kind, est in misses.items():
        need = grid_needed(model, net, w, res.lower, kind == "centred")
        where = ", ".join(f"{n}={v:.6g}" for n, v in zip(model.network_inputs, w))
        print(f"{kind} grids miss the witness ({where}, error {res.lower:.7g}); e.g. {est.points[0]} points per input "
              f"find only {est.value:.7g} (at {', '.join(f'{v:.4g}' for v in est.point)}).")
        if need is None:
            print(f"  up to 2^20 points per input, no {kind} grid has a point near the witness with 99 % of its error")
        else:
            sp = max((b - a) / (need if kind == 'centred' else need - 1) for a, b in zip(lo, hi))
            print(f"  the {kind} grid point nearest the witness first reaches 99 % of its error at {need} points "
                  f"per input (spacing {sp:.3g}, {need ** len(lo):.3g} points in all)")
    print("grid estimates are lower estimates of the sup; only the certified epsilon is a bound\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", nargs="+", default=["quad1d", "aircraft"], metavar="NAME[:CONFIG]")
    ap.add_argument("--network", action="append", default=[], metavar="MODEL=PATH")
    args = ap.parse_args(argv)
    override = dict(item.split("=", 1) for item in args.network)
    for name in args.models:
        demo(name, override.get(name))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
