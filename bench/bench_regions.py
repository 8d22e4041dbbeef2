"""Benchmark: exact activation-region enumeration against brute force (one LP per sign vector).

One hidden layer, n in {8, 12, 16, 24, 32} neurons, input dimension d in {2, 3, 4}, weights and
biases N(0, 1) / sqrt(fan_in) from a seeded generator, box [-1, 1]^d. Ours is
:func:`verify.regions.enumerate_regions` (double-description splitting, no LP in the common case);
brute force is the test oracle ``tests/oracles.py`` without pruning (2^n scipy/HiGHS LPs), run in
the same process where feasible (n <= 16; n <= 12 with ``--quick``). The counts must agree.

Usage::

    .venv/bin/python bench/bench_regions.py [--quick] [--seed 0] [--dims 2 3 4] [--no-brute]

Targets (METHOD/brief): n = 32, d = 4 in at most 20 s; at least 100x faster than brute force at
n = 16. Timings are wall-clock on a shared machine: noisy. Not a test.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tests.oracles import brute_force_patterns
from verify.network import ReluNetwork
from verify.regions import enumerate_regions

NAMES = ("z1", "z2", "z3", "z4", "v")


def make_net(d: int, n: int, seed: int) -> ReluNetwork:
    """Seeded 1-hidden-layer net with weights and biases N(0, 1) / sqrt(fan_in)."""
    rng = np.random.default_rng([seed, d, n])
    W1 = rng.normal(size=(n, d)) / np.sqrt(d)
    b1 = rng.normal(size=n) / np.sqrt(d)
    W2 = rng.normal(size=(1, n)) / np.sqrt(n)
    b2 = rng.normal(size=1) / np.sqrt(n)
    return ReluNetwork(NAMES[-d:], (W1, W2), (b1, b2))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="n in {8, 12, 32}, brute force only for n <= 12")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--dims", type=int, nargs="+", default=[2, 3, 4])
    ap.add_argument("--no-brute", action="store_true", help="skip brute force")
    args = ap.parse_args(argv)
    ns = [8, 12, 32] if args.quick else [8, 12, 16, 24, 32]
    brute_max = 12 if args.quick else 16
    header = f"{'d':>2} {'n':>3} {'regions':>8} {'ours [s]':>9} {'brute [s]':>10} {'LPs/s':>7} {'ratio':>8}"
    print(header)
    print("-" * len(header))
    ok = True
    for d in args.dims:
        for n in ns:
            net = make_net(d, n, args.seed)
            lo, hi = -np.ones(d), np.ones(d)
            t0 = time.perf_counter()
            regions = enumerate_regions(net, lo, hi)
            ours = time.perf_counter() - t0
            brute = rate = ratio = ""
            if n <= brute_max and not args.no_brute:
                t0 = time.perf_counter()
                patterns = brute_force_patterns(net, lo, hi)
                tb = time.perf_counter() - t0
                if set(patterns) != {r.pattern for r in regions}:
                    ok = False
                    print(f"MISMATCH at d={d}, n={n}: brute force {len(patterns)}, ours {len(regions)}")
                brute = f"{tb:10.2f}"
                rate = f"{2 ** n / tb:7.0f}"
                ratio = f"{tb / ours:7.0f}x"
            print(f"{d:>2} {n:>3} {len(regions):>8} {ours:>9.3f} {brute:>10} {rate:>7} {ratio:>8}", flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
