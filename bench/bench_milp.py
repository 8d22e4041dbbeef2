"""Benchmark: exact MILP maximum of a ReLU net over [-1, 1]^4, ours against an OMLT-style baseline.

Ours: LP-tightened neuron bounds (verify.bounds.lp.lp_tightened_bounds), stable neurons without
binaries, and the objective-aware reduction of the last hidden layer (verify.encoding.bigm).
Baseline (built here, in the manner of OMLT's ReluBigMFormulation, not OMLT's code): interval
bounds only, a binary for every hidden neuron. Both through the same HiGHS wrapper with
mip_rel_gap = mip_abs_gap = 0.

Usage::

    .venv/bin/python bench/bench_milp.py [--quick] [--seeds 0 1 2] [--time-limit 600]

Timings are wall-clock on a shared machine: noisy. Not a test.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import pyomo.environ as pyo

from verify.bounds import interval_bounds, lp_tightened_bounds
from verify.encoding.extremes import ExtremeResult, network_extreme
from verify.solvers.highs import SolveResult, solve_model
from verify.network import ReluNetwork

NAMES = ("z1", "z2", "z3", "v")


def make_net(sizes: list[int], seed: int) -> ReluNetwork:
    """Seeded net with weights and biases N(0, 1) / sqrt(fan_in)."""
    rng = np.random.default_rng(seed)
    W = [rng.normal(size=(o, i)) / np.sqrt(i) for i, o in zip(sizes[:-1], sizes[1:])]
    b = [rng.normal(size=o) / np.sqrt(i) for i, o in zip(sizes[:-1], sizes[1:])]
    return ReluNetwork(NAMES[: sizes[0]], tuple(W), tuple(b))


def baseline_max(net: ReluNetwork, lo: np.ndarray, hi: np.ndarray, time_limit: float | None) -> tuple[SolveResult, int, float]:
    """OMLT-style big-M: interval bounds, one binary per hidden neuron (written here)."""
    t0 = time.perf_counter()
    b = interval_bounds(net, lo, hi)
    m = pyo.ConcreteModel()
    m.x = pyo.Var(range(net.n_inputs), bounds=lambda _, i: (lo[i], hi[i]))
    h: list[Any] = [m.x[i] for i in range(net.n_inputs)]
    m.layers = pyo.Block(range(len(net.hidden_sizes)))
    nbin = 0
    for k, (W, bias) in enumerate(zip(net.weights[:-1], net.biases[:-1])):
        blk = m.layers[k]
        n = W.shape[0]
        lo_k, up_k = np.minimum(b.lower[k], 0.0), np.maximum(b.upper[k], 0.0)
        blk.z = pyo.Var(range(n), bounds=(0.0, None))
        blk.q = pyo.Var(range(n), within=pyo.Binary)
        blk.bigm = pyo.ConstraintList()
        nbin += n
        for j in range(n):
            blk.z[j].setub(float(up_k[j]))
            pre = sum(W[j, i] * h[i] for i in range(len(h))) + bias[j]
            blk.bigm.add(blk.z[j] >= pre)
            blk.bigm.add(blk.z[j] <= pre - lo_k[j] * (1 - blk.q[j]))
            blk.bigm.add(blk.z[j] <= up_k[j] * blk.q[j])
        h = [blk.z[j] for j in range(n)]
    W, bias = net.weights[-1], net.biases[-1]
    m.obj = pyo.Objective(expr=sum(W[0, i] * h[i] for i in range(len(h))) + bias[0], sense=pyo.maximize)
    build = time.perf_counter() - t0
    return solve_model(m, point_vars=[m.x[i] for i in range(net.n_inputs)], time_limit=time_limit), nbin, build


def ours_max(net: ReluNetwork, lo: np.ndarray, hi: np.ndarray, time_limit: float | None,
             split_budget: int = 16, cut: bool = True) -> tuple[ExtremeResult, int, float]:
    """verify.encoding.extremes.network_extreme with LP-tightened bounds (what output_range runs)."""
    t0 = time.perf_counter()
    b = lp_tightened_bounds(net, lo, hi, split_budget=split_budget)
    tb = time.perf_counter() - t0
    r, nbin = network_extreme(net, b, sense="max", time_limit=time_limit, incumbent_cut=cut)
    return r, nbin, tb


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller nets (4-32-1, 4-16-16-1), one seed")
    ap.add_argument("--seeds", type=int, nargs="+", default=None, help="network seeds (default 0 1 2; quick: 0)")
    ap.add_argument("--time-limit", type=float, default=600.0, help="seconds per MILP (default 600)")
    ap.add_argument("--split-budget", type=int, default=16, help="LPs per neuron bound (ours; default 16)")
    ap.add_argument("--no-cut", action="store_true", help="ours without the incumbent cut (ablation)")
    args = ap.parse_args(argv)
    archs = [[4, 32, 1], [4, 16, 16, 1]] if args.quick else [[4, 64, 1], [4, 32, 32, 1]]
    seeds = args.seeds if args.seeds is not None else ([0] if args.quick else [0, 1, 2])
    lo, hi = -np.ones(4), np.ones(4)
    print(f"exact max over [-1,1]^4, HiGHS gap 0, time limit {args.time_limit:g}s, split budget {args.split_budget}, "
          f"incumbent cut {not args.no_cut}")
    print("wall-clock seconds on a shared 2-core machine (noisy); nodes/iterations are HiGHS's deterministic work")
    hdr = (f"{'net':<11}{'seed':>4}{'bin b/o':>9}{'base s':>8}{'ours s':>8}{'bnds s':>7}{'ratio':>7}"
           f"{'nodes b/o':>13}{'simplex it b/o':>17}  {'max base':>11} {'max ours':>11}  agree")
    print(hdr)
    print("-" * len(hdr))
    tb_all: dict[str, float] = {}
    to_all: dict[str, float] = {}
    ratios: list[float] = []
    ok_all = True
    for sizes in archs:
        name = "-".join(map(str, sizes))
        tb_all[name] = to_all[name] = 0.0
        for seed in seeds:
            net = make_net(sizes, seed)
            t0 = time.perf_counter()
            rb, nbb, _ = baseline_max(net, lo, hi, args.time_limit)
            tb = time.perf_counter() - t0
            t0 = time.perf_counter()
            ro, nbo, t_bounds = ours_max(net, lo, hi, args.time_limit, args.split_budget, not args.no_cut)
            to = time.perf_counter() - t0
            agree = False
            if rb.status == ro.status == "optimal" and None not in (rb.value, ro.value, ro.point_value):
                vb_, vo_, pv_ = float(rb.value), float(ro.value), float(ro.point_value)  # type: ignore[arg-type]
                agree = abs(vb_ - vo_) <= 1e-6 * (1 + abs(vb_)) and abs(pv_ - vo_) <= 1e-6 * (1 + abs(vo_))
            ok_all &= bool(agree)
            ratios.append(to / tb)
            tb_all[name] += tb
            to_all[name] += to
            tag = "yes" if agree else f"NO ({rb.status}/{ro.status})"
            vb = rb.value if rb.value is not None else float("nan")
            vo = ro.value if ro.value is not None else float("nan")
            print(f"{name:<11}{seed:>4}{f'{nbb}/{nbo}':>9}{tb:>8.2f}{to:>8.2f}{t_bounds:>7.2f}{to / tb:>7.2f}"
                  f"{f'{rb.nodes}/{ro.nodes}':>13}{f'{rb.iterations}/{ro.iterations}':>17}  {vb:>11.6f} {vo:>11.6f}  {tag}")
    print("-" * len(hdr))
    for name, t_base in tb_all.items():
        print(f"{name}: total baseline {t_base:.2f}s, ours {to_all[name]:.2f}s, ratio {to_all[name] / t_base:.3f}")
    gm = float(np.exp(np.mean(np.log(ratios))))
    print(f"geometric mean of per-net ratios ours/baseline: {gm:.3f} (target <= 0.5); all maxima agree: {ok_all}")
    print("times include building the models; 'bnds s' is the bound tightening part of 'ours s'")
    return 0 if ok_all else 1


if __name__ == "__main__":
    raise SystemExit(main())
