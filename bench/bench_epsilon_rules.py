"""Benchmark: the certified epsilon (box tree) with two leaf rules, side by side in the same run.

For each case (a model and a network file) and each leaf rule of
:func:`verify.epsilon.certify_epsilon` (``"first"``: the mean-value enclosure with the Clarke
gradient, the current rule; ``"second"``: the second-order rule), the script prints the sampled
max error (the epsilon result's rigorous lower bound at its witness), the certified epsilon, the
ratio epsilon / lower, the leaves, the certify seconds and the trusted kernel's
:func:`verify.check.check_error_bound` seconds on the tree (the claim document of
:func:`verify.audit.error_bound_claim` after a JSON round trip, as a file is read; the parse is
timed apart). An untimed one-leaf run of every rule comes first, so that one-time costs do not
fall on the rule timed first. Each rule other than the baseline (``first`` when it is run, else
the first rule listed) gets its ratios new / old of epsilon, leaves, certify and kernel seconds.

Usage::

    .venv/bin/python bench/bench_epsilon_rules.py [--cases quad1d_3-5-1 quad1d_3-16-1 ... aircraft_2-5-1]
        [--rules first second] [--target-ratio 1.01] [--time-limit 120] [--max-leaves 60000]
        [--no-kernel] [--no-warmup] [--json out.json]

The cases are the shipped networks (``models/*/network.json``) and the Quad1D networks of
``bench/networks/`` (``verify train quad1d --hidden H --seed 0 --out bench/networks/...``); a case
whose network file is missing is skipped with a message. A rule that this version of
``certify_epsilon`` does not offer (no ``rule=`` parameter: only ``first`` exists) is skipped with
a message. Timings are wall-clock on a shared machine: noisy (ratios are measured in the same run).
Not a test.
"""

from __future__ import annotations

import argparse
import inspect
import json
import math
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from verify.epsilon import EpsilonResult, certify_epsilon  # noqa: E402
from verify.model import load_model  # noqa: E402
from verify.network import ReluNetwork, load_network  # noqa: E402

#: name -> (model, network file relative to the project root), in the default order.
CASES: dict[str, tuple[str, str]] = {
    "quad1d_3-5-1": ("quad1d", "models/quad1d/network.json"),
    "quad1d_3-16-1": ("quad1d", "bench/networks/quad1d_3-16-1.json"),
    "quad1d_3-32-1": ("quad1d", "bench/networks/quad1d_3-32-1.json"),
    "quad1d_3-16-16-1": ("quad1d", "bench/networks/quad1d_3-16-16-1.json"),
    "quad1d_3-32-32-1": ("quad1d", "bench/networks/quad1d_3-32-32-1.json"),
    "aircraft_2-5-1": ("aircraft", "models/aircraft/network.json"),
}
#: The leaf rules the benchmark knows; ``first`` is the rule used when ``rule=`` does not exist.
RULES = ("first", "second")


def rule_supported() -> bool:
    """True when :func:`certify_epsilon` takes a ``rule=`` keyword (else only ``first`` exists)."""
    return "rule" in inspect.signature(certify_epsilon).parameters


def kernel_check(model: Any, net: ReluNetwork, res: EpsilonResult) -> dict[str, Any]:
    """The trusted kernel's :func:`verify.check.check_error_bound` on the claim document of
    :func:`verify.audit.error_bound_claim`, read back from its JSON text with
    :func:`verify.check.load_exact` (parse timed apart from the check)."""
    from verify.audit import error_bound_claim
    from verify.check import CheckFailure, check_error_bound, load_exact

    text = json.dumps(error_bound_claim(model, net, res.epsilon, res.tree))
    t = time.perf_counter()
    doc = load_exact(text, "error-bound claim")
    parse = time.perf_counter() - t
    t = time.perf_counter()
    try:
        leaves = check_error_bound(doc)
    except CheckFailure as exc:
        return {"accepted": False, "seconds": time.perf_counter() - t, "parse_seconds": parse,
                "leaves": 0, "reason": str(exc).splitlines()[0]}
    return {"accepted": True, "seconds": time.perf_counter() - t, "parse_seconds": parse, "leaves": leaves}


def _rule_kw(rule: str) -> dict[str, Any]:
    return {"rule": rule} if rule_supported() else {}


def warm_up(model: Any, net: ReluNetwork, rules: list[str], kernel: bool) -> None:
    """Untimed one-leaf runs of every rule (and of the kernel), so that one-time costs of a model and
    a network (compiled expressions, caches) do not fall on whichever rule is timed first."""
    for rule in rules:
        res = certify_epsilon(model, net, target_ratio=1e6, max_leaves=1, time_limit=5.0, **_rule_kw(rule))
        if kernel:
            kernel_check(model, net, res)


def run_rule(model: Any, net: ReluNetwork, rule: str, args: argparse.Namespace) -> dict[str, Any]:
    """One certify_epsilon run with ``rule`` (no ``rule=`` keyword when it is not supported), then the kernel check."""
    kw: dict[str, Any] = {"target_ratio": args.target_ratio, "max_leaves": args.max_leaves, "time_limit": args.time_limit,
                          **_rule_kw(rule)}
    t = time.perf_counter()
    res = certify_epsilon(model, net, **kw)
    wall = time.perf_counter() - t
    row: dict[str, Any] = {
        "rule": rule,
        "lower": res.lower,
        "witness": list(res.witness),
        "epsilon": res.epsilon,
        "epsilon_float": res.epsilon_float,
        "ratio": res.ratio,
        "leaves": res.leaves,
        "status": res.status,
        "certify_seconds": res.seconds,
        "certify_wall_seconds": wall,
        "evaluations": list(res.evaluations),
        "worst_leaf": {"lower": list(res.worst_lower), "upper": list(res.worst_upper), "bound": res.worst_bound},
    }
    row["kernel"] = None if args.no_kernel else kernel_check(model, net, res)
    return row


def _div(a: float | None, b: float | None) -> float | None:
    if a is None or b is None or not (math.isfinite(a) and math.isfinite(b)) or b == 0:
        return None
    return a / b


def _f(x: float | None, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def run_case(name: str, rules: list[str], args: argparse.Namespace) -> dict[str, Any] | None:
    """All rules on one case; None when its network file is missing."""
    model_name, rel = CASES[name]
    path = ROOT / rel
    if not path.is_file():
        print(f"{name}: no network at {rel}: skipped")
        return None
    model = load_model(model_name)
    net = load_network(path)
    training = net.metadata.get("training", {}) if isinstance(net.metadata, dict) else {}
    train_err = training.get("sampled_max_error")
    print(f"{name}: {model_name}, network {rel} ({'-'.join(map(str, net.layer_sizes))}), training's sampled max "
          f"error {_f(train_err, '.6g')} (grid {training.get('eval_grid_per_dim', '?')}^{net.n_inputs})")
    if not args.no_warmup:
        warm_up(model, net, rules, not args.no_kernel)
    rows = []
    for rule in rules:
        row = run_rule(model, net, rule, args)
        rows.append(row)
        k = row["kernel"]
        ktxt = ("kernel skipped" if k is None else
                f"kernel {k['seconds']:.2f} s (+ parse {k['parse_seconds']:.2f} s)" if k["accepted"] else
                f"kernel REJECTED after {k['seconds']:.2f} s: {k['reason']}")
        print(f"  {rule:>6}: lower {row['lower']:.9g}, epsilon {row['epsilon']}, ratio {row['ratio']:.5f} ({row['status']}), "
              f"{row['leaves']} leaves, certify {row['certify_seconds']:.2f} s, {ktxt}")
    base = next((r for r in rows if r["rule"] == "first"), rows[0])
    for r in rows:
        kb, kr = base["kernel"], r["kernel"]
        r["vs"] = base["rule"]
        r["new_over_old"] = {
            "epsilon": _div(r["epsilon_float"], base["epsilon_float"]),
            "leaves": _div(r["leaves"], base["leaves"]),
            "certify_seconds": _div(r["certify_seconds"], base["certify_seconds"]),
            "kernel_seconds": None if kb is None or kr is None or not (kb["accepted"] and kr["accepted"])
            else _div(kr["seconds"], kb["seconds"]),
        }
    return {"case": name, "model": model_name, "network": rel, "layers": list(net.layer_sizes),
            "training_sampled_max_error": train_err, "rules": rows}


def print_table(results: list[dict[str, Any]]) -> None:
    """One line per case and rule: the figures and the ratios new / old against the baseline rule."""
    head = (f"{'case':<17} {'rule':>6} | {'lower':>11} {'epsilon':>11} {'eps/low':>8} | {'leaves':>7} "
            f"{'cert s':>7} {'kern s':>7} | {'eps n/o':>7} {'leav n/o':>8} {'cert n/o':>8} {'kern n/o':>8}")
    print()
    print(head)
    print("-" * len(head))
    for c in results:
        for r in c["rules"]:
            k = r["kernel"]
            ks = None if k is None else (k["seconds"] if k["accepted"] else math.nan)
            ktxt = "-" if ks is None else ("REJ" if math.isnan(ks) else f"{ks:.2f}")
            q = r["new_over_old"]
            same = r["rule"] == r["vs"]
            print(f"{c['case']:<17} {r['rule']:>6} | {r['lower']:>11.6g} {r['epsilon_float']:>11.6g} {r['ratio']:>8.5f} | "
                  f"{r['leaves']:>7} {r['certify_seconds']:>7.2f} {ktxt:>7} | "
                  + ("" if same else f"{_f(q['epsilon'], '.4f'):>7} {_f(q['leaves'], '.3f'):>8} "
                     f"{_f(q['certify_seconds'], '.3f'):>8} {_f(q['kernel_seconds'], '.3f'):>8}"))
    print("lower = rigorous error at the witness (a sampled max, lower bound of the sup); n/o = this rule / "
          f"the baseline rule of the case ({results[0]['rules'][0]['vs'] if results else '-'})")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES), metavar="NAME",
                    help=f"cases to run (default: all of {', '.join(CASES)})")
    ap.add_argument("--rules", nargs="+", default=list(RULES), choices=list(RULES),
                    help="leaf rules of certify_epsilon (default: first second)")
    ap.add_argument("--target-ratio", type=float, default=1.01)
    ap.add_argument("--time-limit", type=float, default=120.0, help="certify_epsilon's refinement budget per run (s)")
    ap.add_argument("--max-leaves", type=int, default=60000)
    ap.add_argument("--no-kernel", action="store_true", help="skip the kernel check")
    ap.add_argument("--no-warmup", action="store_true", help="skip the untimed one-leaf run of each rule before the timed runs")
    ap.add_argument("--json", type=Path, default=None, metavar="OUT", help="write the figures as JSON")
    args = ap.parse_args(argv)
    rules = list(dict.fromkeys(args.rules))
    if not rule_supported():
        for r in rules:
            if r != "first":
                print(f"rule {r!r}: certify_epsilon has no rule= parameter in this version (only 'first'): skipped")
        rules = [r for r in rules if r == "first"]
        if not rules:
            sys.stderr.write("bench_epsilon_rules: no runnable rule (only 'first' exists in this version)\n")
            return 2
    print(f"certified epsilon by leaf rule: {platform.python_implementation()} {platform.python_version()}, "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}; rules {', '.join(rules)}; target ratio "
          f"{args.target_ratio}, max leaves {args.max_leaves}, time limit {args.time_limit:g} s")
    results = [c for c in (run_case(name, rules, args) for name in dict.fromkeys(args.cases)) if c is not None]
    if results:
        print_table(results)
    if args.json:
        meta = {"rules": rules, "rule_parameter": rule_supported(), "target_ratio": args.target_ratio,
                "max_leaves": args.max_leaves, "time_limit": args.time_limit, "cpus": os.cpu_count(),
                "python": platform.python_version()}
        args.json.write_text(json.dumps({"settings": meta, "cases": results}, indent=1) + "\n")
        print(f"figures written to {args.json}")
    rejected = [f"{c['case']} {r['rule']}" for c in results for r in c["rules"] if r["kernel"] and not r["kernel"]["accepted"]]
    if rejected:
        sys.stderr.write(f"bench_epsilon_rules: the kernel rejected {', '.join(rejected)}\n")
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
