"""Benchmark: certified epsilon (box tree), the kernel's check of that tree, and the MILP second pass.

For each model with a network: :func:`verify.epsilon.certify_epsilon` (leaves, seconds, ratio
epsilon / witness), the trusted kernel's ``check_error_bound`` on the tree (seconds, after a JSON
round trip, as a certificate is read), and optionally :func:`verify.epsilon.search_error_counterexample`
for a claim of epsilon x 1.05 (expected: verified) and of the witness x 0.99 (expected: refuted).

Usage::

    .venv/bin/python bench/bench_errorbound.py [--models quad1d aircraft quad1d:paper] [--ratio 1.01]
        [--network aircraft=/path/net.json] [--no-kernel] [--search]

A model whose network file is missing is skipped with a message. Timings are wall-clock on a
shared machine: noisy. Not a test.
"""

from __future__ import annotations

import argparse
import sys
import time
from fractions import Fraction
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from verify.epsilon import (  # noqa: E402
    EpsilonResult,
    certify_epsilon,
    search_error_counterexample,
)
from verify.model import load_model  # noqa: E402
from verify.network import ReluNetwork, load_network  # noqa: E402


def kernel_check(model: Any, net: ReluNetwork, res: EpsilonResult) -> tuple[float, int, str]:
    """The trusted kernel's public error-bound check (:func:`verify.check.check_error_bound`) on the
    claim document of :func:`verify.audit.error_bound_claim`, after a JSON round trip (as a file is read)."""
    from verify.audit import kernel_check_epsilon
    from verify.check import CheckFailure

    try:
        t = time.perf_counter()
        leaves = kernel_check_epsilon(model, net, res.epsilon, res.tree)
        return time.perf_counter() - t, leaves, "check_error_bound"
    except CheckFailure as exc:
        print(f"    kernel: REJECTED: {exc}")
    return float("nan"), 0, "rejected"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", nargs="+", default=["quad1d", "aircraft"], metavar="NAME[:CONFIG]")
    ap.add_argument("--ratio", type=float, default=1.01)
    ap.add_argument("--max-leaves", type=int, default=60000)
    ap.add_argument("--network", action="append", default=[], metavar="MODEL=PATH", help="use another network file")
    ap.add_argument("--no-kernel", action="store_true", help="skip the kernel check")
    ap.add_argument("--search", action="store_true", help="also run the MILP counterexample search")
    args = ap.parse_args(argv)
    override = dict(item.split("=", 1) for item in args.network)
    for spec in args.models:
        name, _, config = spec.partition(":")
        model = load_model(name, config=config or None)
        path = Path(override.get(spec, model.network_path))
        if not path.is_file():
            print(f"{spec}: no network at {path}: skipped")
            continue
        net = load_network(path)
        print(f"{spec}: network {path} ({'-'.join(map(str, net.layer_sizes))}), box "
              f"{[f'[{float(a):g}, {float(b):g}]' for a, b in zip(*model.workspace_exact)]}")
        res = certify_epsilon(model, net, target_ratio=args.ratio, max_leaves=args.max_leaves)
        print(f"  certify_epsilon: epsilon = {res.epsilon}, witness = {res.lower:.9g} at {res.witness}")
        print(f"    leaves {res.leaves}, {res.seconds:.2f} s, ratio {res.ratio:.5f} ({res.status}), "
              f"float/rigorous evaluations {res.evaluations[0]}/{res.evaluations[1]}")
        print(f"    worst leaf [{', '.join(f'{a:.4g}..{b:.4g}' for a, b in zip(res.worst_lower, res.worst_upper))}]"
              f" bound {res.worst_bound:.9g}")
        if not args.no_kernel:
            secs, leaves, label = kernel_check(model, net, res)
            if leaves:
                print(f"  kernel {label}: accepted {leaves} leaves in {secs:.2f} s "
                      f"({1e6 * secs / leaves:.0f} us per leaf)")
        if args.search:
            for claim, label in ((Fraction(res.epsilon) * Fraction(105, 100), "epsilon x 1.05"),
                                 (Fraction(repr(res.lower)) * Fraction(99, 100), "witness x 0.99")):
                s = search_error_counterexample(model, net, claim, time_limit=300)
                print(f"  search ({label}): {s.status} in {s.seconds:.2f} s, {s.boxes} boxes, {s.milps} MILPs; {s.reason}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
