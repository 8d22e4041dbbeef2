"""Command line: ``verify <subcommand>``. Exit codes (contracts section 5):
0 success, 1 refuted/invalid, 2 bad input or usage, 3 inconclusive or not applicable.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from .errors import SolverError, VerifyError

EXIT_OK, EXIT_REFUTED, EXIT_BAD_INPUT, EXIT_INCONCLUSIVE = 0, 1, 2, 3

log = logging.getLogger("verify")


class _Parser(argparse.ArgumentParser):
    """argparse that exits with code 2 and a one-line message (its default is also 2)."""

    def error(self, message: str) -> Any:  # type: ignore[override]
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def _emit(obj: dict[str, Any]) -> None:
    sys.stdout.write(json.dumps(obj, indent=1, default=_json_default) + "\n")


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


class Progress:
    """A one-line progress bar on stderr, shown only when stderr is a terminal."""

    def __init__(self, label: str, *, enabled: bool | None = None) -> None:
        self.label = label
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self._last = -1

    def __call__(self, frac: float) -> None:
        if not self.enabled:
            return
        pct = int(100 * min(max(frac, 0.0), 1.0))
        if pct == self._last:
            return
        self._last = pct
        bar = "#" * (pct // 4)
        sys.stderr.write(f"\r{self.label} [{bar:<25}] {pct:3d}%")
        if pct >= 100:
            sys.stderr.write("\n")
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled and self._last < 100:
            self(1.0)


# ----------------------------------------------------------------------------------------------
# subcommands
# ----------------------------------------------------------------------------------------------
def _floats(values: Sequence[str] | None, name: str) -> np.ndarray | None:
    from .errors import InputError

    if values is None:
        return None
    try:
        arr = np.array([float(v) for v in values])
    except ValueError:
        raise InputError(f"{name}: expected numbers, found {' '.join(values)}") from None
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: expected finite numbers")
    return arr


def cmd_regions(args: argparse.Namespace) -> int:
    from .errors import InputError
    from .network import load_network
    from .regions import enumerate_regions

    net = load_network(args.network)
    lo, hi = _floats(args.lower, "--lower"), _floats(args.upper, "--upper")
    if lo is None or hi is None:
        box = net.input_box
        if box is None:
            raise InputError(f"{args.network}: no input_lower/input_upper stored; give --lower and --upper")
        lo = box[0] if lo is None else lo
        hi = box[1] if hi is None else hi
    for name, arr in (("--lower", lo), ("--upper", hi)):
        if arr.shape != (net.n_inputs,):
            raise InputError(f"{name}: expected {net.n_inputs} numbers ({' '.join(net.inputs)}), found {arr.size}")
    if np.any(lo >= hi):
        raise InputError("--lower: each lower bound must be below its upper bound")
    t0 = time.perf_counter()
    regions = enumerate_regions(net, lo, hi)
    dt = time.perf_counter() - t0
    if args.json:
        _emit(
            {
                "regions": len(regions),
                "inputs": list(net.inputs),
                "lower": lo,
                "upper": hi,
                "hidden": list(net.hidden_sizes),
                "seconds": dt,
                "list": [
                    {
                        "pattern": "".join("1" if a else "0" for a in r.pattern),
                        "interior_point": r.interior_point,
                        "affine": {"c": r.c, "c0": r.c0},
                        "facets": int(r.polytope.A.shape[0]),
                    }
                    for r in regions
                ]
                if args.list
                else None,
            }
        )
    else:
        print(f"{len(regions)} full-dimensional activation regions of a {net.n_inputs}-"
              f"{'-'.join(map(str, net.hidden_sizes))}-1 network in the box "
              f"[{', '.join(f'{a:g}..{b:g}' for a, b in zip(lo, hi))}] ({dt:.3f} s)")
    return EXIT_OK


def cmd_train(args: argparse.Namespace) -> int:
    from .model import load_model
    from .network import save_network
    from .network.train import TrainSettings, train_network

    model = load_model(args.model, config=args.config)
    settings = TrainSettings(
        hidden=tuple(args.hidden),
        seed=args.seed,
        mse_steps=args.mse_steps,
        minimax_steps=args.minimax_steps,
        restarts=args.restarts,
    )
    lo, hi = model.workspace
    bar = Progress(f"training {model.name}")
    res = train_network(model.target, model.network_inputs, lo, hi, settings=settings, progress=bar)
    bar.close()
    out = Path(args.out) if args.out else model.network_path
    meta = dict(res.network.metadata)
    meta["model"] = model.name
    meta["config"] = model.config
    from .network import ReluNetwork

    net = ReluNetwork(res.network.inputs, res.network.weights, res.network.biases, meta)
    save_network(net, out)
    summary = {
        "network": str(out),
        "model": model.name,
        "config": model.config,
        "hidden": list(settings.hidden),
        "sampled_max_error": res.sampled_max_error,
        "sampled_rms_error": res.sampled_rms_error,
        "eval_grid_per_dim": res.eval_grid,
        "seconds": res.seconds,
    }
    if args.json:
        _emit(summary)
    else:
        print(f"wrote {out}: {model.network_inputs} -> {settings.hidden} -> 1, sampled max error "
              f"{res.sampled_max_error:.3e} on a {res.eval_grid}^{len(lo)} grid (a lower estimate of the "
              f"sup, not a bound) in {res.seconds:.1f} s")
    return EXIT_OK


def cmd_level(args: argparse.Namespace) -> int:
    from .errors import InputError
    from .level import LevelProblem, level_miqp, level_qp

    path = Path(args.problem)
    if not path.is_file():
        raise InputError(f"{path}: no such problem file")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not valid JSON ({exc})") from None
    problem = LevelProblem.from_dict(data, source=str(path))
    methods = ["qp", "miqp"] if args.method == "both" else [args.method]
    results = {}
    for m in methods:
        if m == "scip":
            try:
                from .milp.scip import level_scip, scip_available
            except ImportError as exc:  # pragma: no cover - depends on the install
                raise InputError(f"--method scip: {exc}") from None
            if not scip_available():
                raise InputError("--method scip: pyscipopt is not installed (pip install 'flatcert[scip]')")
            results[m] = level_scip(problem)
        else:
            results[m] = (level_qp if m == "qp" else level_miqp)(problem)
    main_res = results[methods[0]]
    out: dict[str, Any] = main_res.to_dict()
    out["tightened_bound"] = problem.bound
    if len(methods) == 2:
        a, b = results["qp"].level, results["miqp"].level
        out["methods"] = {m: r.to_dict() for m, r in results.items()}
        out["agreement_rel"] = abs(a - b) / max(abs(a), abs(b), 1e-300)
    if args.json:
        _emit(out)
    else:
        act = main_res.active
        where = (f"network bound ({'+' if act.get('sign', 1) > 0 else '-'}{problem.bound:.6g})"
                 if act.get("kind") == "network"
                 else f"workspace face {act.get('input')} = {act.get('value')}")
        for m, r in results.items():
            print(f"level ({m}): {r.level:.10g}  active piece: {where if r is main_res else r.active.get('kind')}  "
                  f"witness z* = [{', '.join(f'{x:.6g}' for x in r.witness)}]  ({r.seconds:.3f} s)")
        if len(methods) == 2:
            print(f"relative difference qp vs miqp: {out['agreement_rel']:.2e}")
        print("note: floating-point optimum, not a certificate (see `verify certify`)")
    return EXIT_OK


def cmd_check(args: argparse.Namespace) -> int:
    from .check import CheckFailure, check_file

    t0 = time.perf_counter()
    try:
        result = check_file(args.certificate)
    except FileNotFoundError:
        sys.stderr.write(f"verify check: error: {args.certificate}: no such file\n")
        return EXIT_BAD_INPUT
    except (ValueError, UnicodeDecodeError) as exc:
        sys.stderr.write(f"verify check: error: {args.certificate}: not valid JSON ({str(exc).splitlines()[0]})\n")
        return EXIT_BAD_INPUT
    except CheckFailure as exc:
        out = {"valid": False, "link": exc.link, "reason": str(exc), "seconds": time.perf_counter() - t0}
        if args.json:
            _emit(out)
        else:
            print(f"INVALID: {exc}")
        return EXIT_BAD_INPUT if exc.link == "structure" else EXIT_REFUTED
    result["seconds"] = time.perf_counter() - t0
    result["valid"] = result["status"] != "inconclusive"
    if args.json:
        _emit(result)
    elif result["status"] == "inconclusive":
        print("INCONCLUSIVE: the certificate claims nothing (status 'inconclusive'); nothing to check")
    elif result["status"] == "refuted":
        print("VALID REFUTATION: the certificate's counterexample re-evaluates as one")
    else:
        trees = ", ".join(f"{k.replace('_leaves', '').replace('_', ' ')} tree: {v} leaves"
                          for k, v in result.items() if k.endswith("_leaves"))
        print(f"VALID: every link holds ({trees}) in {result['seconds']:.2f} s")
    return EXIT_INCONCLUSIVE if result["status"] == "inconclusive" else EXIT_OK


def cmd_certify(args: argparse.Namespace) -> int:
    from .certificate import write_certificate
    from .errors import Verdict
    from .pipeline import certify_model

    bar = Progress("certifying")
    if args.method == "direct":
        from .direct_certificate import certify_direct_model
        from .errors import InputError

        if args.network:
            raise InputError("--network: the direct method certifies phi_u itself and takes no network")
        outcome = certify_direct_model(args.model, config=args.config, gain_name=args.gain)
    else:
        outcome = certify_model(args.model, config=args.config, gain_name=args.gain, network_path=args.network,
                                progress=lambda stage, f: bar(f))
    bar.close()
    out = Path(args.out) if args.out else None
    if out is not None:
        write_certificate(outcome.certificate, out)
    if args.json:
        _emit({"status": outcome.status.value, "certificate": str(out) if out else None,
               "level": outcome.certificate["level"], "epsilon": outcome.certificate["epsilon"],
               "reason": outcome.certificate.get("reason"), "timings": outcome.timings,
               "summary": outcome.certificate.get("summary")})
    else:
        for line in outcome.lines:
            print(line)
        total = sum(outcome.timings.values())
        print(f"time: {total:.2f} s (" + ", ".join(f"{k} {v:.2f}" for k, v in outcome.timings.items()) + ")")
        if out is not None:
            print(f"wrote {out}; re-check it with: verify check {out}")
        print(f"STATUS: {outcome.status.value.upper()}")
    return {Verdict.VERIFIED: EXIT_OK, Verdict.REFUTED: EXIT_REFUTED}.get(outcome.status, EXIT_INCONCLUSIVE)


# ----------------------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="verify", description="Certified invariant sets for flat systems with ReLU-network constraints.")
    p.add_argument("-v", "--verbose", action="count", default=0, help="more log output (repeatable)")
    p.add_argument("-q", "--quiet", action="store_true", help="only errors on stderr")
    sub = p.add_subparsers(dest="command", metavar="SUBCOMMAND", parser_class=_Parser)

    r = sub.add_parser("regions", help="full-dimensional activation regions of a network inside a box")
    r.add_argument("network", help="network file (JSON, ONNX or torch)")
    r.add_argument("--lower", nargs="+", metavar="X", help="one lower bound per network input")
    r.add_argument("--upper", nargs="+", metavar="X", help="one upper bound per network input")
    r.add_argument("--json", action="store_true", help="print one JSON object")
    r.add_argument("--list", action="store_true", help="with --json: include every region")
    r.set_defaults(func=cmd_regions)

    t = sub.add_parser("train", help="train the ReLU approximation of a model's phi_u")
    t.add_argument("model", help="shipped model name (quad1d, aircraft) or a model folder")
    t.add_argument("--config", help="named configuration of the model (workspace + network)")
    t.add_argument("--hidden", type=int, nargs="+", default=[5], metavar="W", help="hidden layer widths (default: 5)")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--mse-steps", type=int, default=3000)
    t.add_argument("--minimax-steps", type=int, default=4000)
    t.add_argument("--restarts", type=int, default=3)
    t.add_argument("--out", help="output file (default: the model's network file)")
    t.add_argument("--json", action="store_true")
    t.set_defaults(func=cmd_train)

    lv = sub.add_parser("level", help="the largest invariant level for a problem file (contracts section 4)")
    lv.add_argument("problem", help="problem JSON file")
    lv.add_argument("--method", choices=["qp", "miqp", "both", "scip"], default="qp",
                    help="per-region QPs, branch-and-bound MIQP over the big-M encoding, both (cross-check), "
                         "or SCIP on the big-M MIQP (optional: pip install 'flatcert[scip]')")
    lv.add_argument("--json", action="store_true")
    lv.set_defaults(func=cmd_level)

    ck = sub.add_parser("check", help="the independent exact checker: exit 0 only if every link holds")
    ck.add_argument("certificate", help="certificate JSON file")
    ck.add_argument("--json", action="store_true")
    ck.set_defaults(func=cmd_check)

    ce = sub.add_parser("certify", help="Procedure 1 plus the second pass; writes a certificate")
    ce.add_argument("model", help="shipped model name (quad1d, aircraft) or a model folder")
    ce.add_argument("--config", help="named configuration of the model (workspace + network)")
    ce.add_argument("--gain", help="gain preset name (default: the model's default preset)")
    ce.add_argument("--network", help="network file (default: the configuration's network)")
    ce.add_argument("--method", choices=["network", "direct"], default="network",
                    help="network: the paper's route (default); direct: a box tree on phi_u alone, no network (the baseline)")
    ce.add_argument("--out", help="certificate file to write")
    ce.add_argument("--json", action="store_true")
    ce.set_defaults(func=cmd_certify)

    from .control.cli import add_simulate_parser

    add_simulate_parser(sub)

    from .report.cli import add_audit_parser, add_report_parser

    add_report_parser(sub)
    add_audit_parser(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help(sys.stderr)
        return EXIT_BAD_INPUT
    level = logging.ERROR if args.quiet else (logging.WARNING, logging.INFO, logging.DEBUG)[min(args.verbose, 2)]
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.func(args))
    except SolverError as exc:
        sys.stderr.write(f"verify {args.command}: inconclusive: {str(exc).splitlines()[0]}\n")
        return EXIT_INCONCLUSIVE
    except VerifyError as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        sys.stderr.write(f"verify {args.command}: error: {msg}\n")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        return 130
