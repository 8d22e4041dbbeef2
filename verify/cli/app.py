"""Command line: ``verify <subcommand>``. Exit codes (contracts section 5):
0 success, 1 refuted/invalid, 2 bad input or usage, 3 inconclusive or not applicable; and 141
(128 + SIGPIPE) when stdout is closed before the output is written (``verify ... | head``).

Every error is one line on stderr: ``verify CMD: error: FILE: FIELD: ...`` for bad input (exit 2),
``verify CMD: internal error (...)`` for a bug (exit 2; ``-vv`` shows the traceback). Output paths are
checked before any work (:mod:`verify.files.outpaths`); input files are read strictly (:mod:`verify.files.jsonio`).

JSON output. ``--json`` prints one JSON object on stdout, indented by one space, and the same rule
holds for every subcommand: every numeric field is a JSON number (a float, or a list of floats), so
a script reads ``level`` or ``epsilon`` the same way whichever subcommand printed it. Where the value
is exact in a certificate or an input (a certified level, epsilon, u_bar, a workspace bound, a
claimed epsilon), its exact spelling, the certificate's decimal or ``"p/q"`` string, is given beside
it as ``<key>_exact`` (a list of strings beside a list of floats): the float is the nearest double,
for reading; the ``_exact`` string is what was certified. Objects that are certificate data
themselves (a certificate's ``summary``, an embedded network, the box-tree ``proof`` of an audited
claim) are copied with the certificate format's own spelling (contracts section 3).
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import time
import traceback
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from verify.cli.common import (
    EXIT_BAD_INPUT,
    EXIT_INCONCLUSIVE,
    EXIT_OK,
    EXIT_REFUTED,
    EXIT_STDOUT_CLOSED,
    Parser,
    Progress,
    add_allow_pickle,
    add_parallel_options,
    command,
    emit_json,
    exact_number_fields,
    float_above,
    int_in,
    parallel_engine,
    positive_float,
    set_progress_mode,
)
from verify.errors import SolverError, VerifyError, exit_code, first_line
from verify.files.outpaths import check_output_file

# the defaults the help texts show, each defined once in a light module (the stages stay unloaded)
from verify.numeric.defaults import (
    DIRECT_MAX_BOXES,
    EPSILON_TARGET_RATIO,
    REFIT_SEARCH_BUDGET,
    REFIT_SEARCH_ROUNDS,
)

#: Loggers of the solvers and modelling layers below the toolkit. They relay every solver log line
#: (HiGHS through Pyomo's appsi: thousands per certify run), so they stay at WARNING unless -vv.
SOLVER_LOGGERS = ("pyomo", "highspy", "casadi")

logger = logging.getLogger(__name__)


def _emit(obj: dict[str, Any]) -> None:
    emit_json(obj, indent=1)


def _with_exact(out: dict[str, Any], key: str, value: Any) -> None:
    """Set ``out[key]`` to the float form of the exact ``value`` and ``out[key + "_exact"]`` to its spelling."""
    out[key], out[f"{key}_exact"] = exact_number_fields(value)


# ----------------------------------------------------------------------------------------------
# subcommands
# ----------------------------------------------------------------------------------------------
def _floats(values: Sequence[str] | None, name: str) -> np.ndarray | None:
    from verify.errors import InputError

    if values is None:
        return None
    try:
        arr = np.array([float(v) for v in values])
    except ValueError:
        raise InputError(f"{name}: expected numbers, found {' '.join(values)}") from None
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: expected finite numbers")
    return arr


def _pattern(bits: Sequence[bool]) -> str:
    """An activation pattern as a string of ``1`` (active) and ``0`` (inactive), in neuron order."""
    return "".join("1" if a else "0" for a in bits)


def _numbers(values: Sequence[float] | np.ndarray, digits: int = 6) -> str:
    """Numbers as a reader writes them, ``-0.1, 0.25`` (``digits`` significant digits)."""
    return ", ".join(f"{float(x):.{digits}g}" for x in values)


def _load_named_network(path: str, inputs: Sequence[str] | None, *, allow_pickle: bool) -> Any:
    """Load a network file with ``--inputs`` (for ONNX/torch files that carry no names); a file
    without names and no ``--inputs`` is bad input whose message says how to give them."""
    from verify.errors import InputError
    from verify.network import load_network

    try:
        return load_network(path, inputs=None if inputs is None else list(inputs), allow_pickle=allow_pickle)
    except InputError as exc:
        if inputs is None and "does not name its inputs" in str(exc):
            raise InputError(f"{exc}: give them with --inputs NAME ... (e.g. --inputs z1 z2 v)") from None
        raise


@command()
def cmd_regions(args: argparse.Namespace) -> int:
    """Run ``verify regions``: count (and list) the full-dimensional activation regions of a network in a box."""
    from verify.errors import InputError
    from verify.regions import enumerate_regions

    net = _load_named_network(args.network, args.inputs, allow_pickle=args.allow_pickle)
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
                        "pattern": _pattern(r.pattern),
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
        if args.list:
            width = max(len("pattern"), sum(net.hidden_sizes))
            print(f"  {'region':>6}  {'pattern':<{width}}  {'facets':>6}  interior point ({', '.join(net.inputs)})")
            for k, r in enumerate(regions):
                print(f"  {k:>6}  {_pattern(r.pattern):<{width}}  {int(r.polytope.A.shape[0]):>6}  "
                      f"{_numbers(r.interior_point)}")
    return EXIT_OK


#: Widths tried, in order, when ``verify train`` selects the width (``--hidden`` not given).
TRAIN_WIDTHS = (5, 8, 16, 32, 64)
#: Default target of the width selection: a sampled sup error of this fraction of u_bar/u_scale.
TRAIN_TARGET_FRACTION = 0.015


def _jobs(args: argparse.Namespace) -> int:
    """Worker processes for the training restarts: ``--jobs``; by default one per restart, up to two
    per core. The restarts are equal in size and indivisible: with one process per core, 3 restarts
    on 2 cores leave one core idle while the third runs alone (3-32-1 Quad1D: 167 s); one process per
    restart shares both cores to the end (125 s). The networks are the same for any number."""
    import os

    return args.jobs if args.jobs is not None else max(1, min(args.restarts, 2 * (os.cpu_count() or 1)))


def _search_note(rf: dict[str, Any]) -> str:
    """The refit's search rounds for the line ``verify train`` prints (nothing when none ran)."""
    n = rf.get("search_rounds", 0)
    if not n:
        return ""
    return f", {n} search round{'s' if n != 1 else ''}: {rf.get('search_points', 0)} points above the sampled sup"


def _train_one(model: Any, args: argparse.Namespace, hidden: tuple[int, ...]) -> dict[str, Any]:
    """Train one network (and refit it unless ``--no-refit``); its figures and the network."""
    from verify.training import train_for_sup

    with Progress(f"training {model.name} ({'-'.join(map(str, hidden))})") as bar:
        tn = train_for_sup(model, hidden, seed=args.seed, mse_steps=args.mse_steps, minimax_steps=args.minimax_steps,
                           restarts=args.restarts, refit=args.refit, progress=lambda f: bar.stage("torch", f),
                           jobs=_jobs(args), refit_progress=bar.counter("minimax refit", "rounds"),
                           search_rounds=args.search_rounds)
    return {"network": tn.network, **tn.summary()}


@command()
def cmd_sweep(args: argparse.Namespace) -> int:
    """Run ``verify sweep``: train and certify one network per width (and depth); print the table,
    write networks, certificates, ``sweep.json`` and ``sweep.png`` to ``--out``."""
    from pathlib import Path

    from verify.certify.sweep import run_sweep

    out_dir = None
    if args.out is not None:
        out_dir = Path(args.out)
        if out_dir.exists() and not out_dir.is_dir():
            from verify.errors import InputError

            raise InputError(f"{out_dir}: --out: expected a folder")
    with parallel_engine(args) as engine:
        res = run_sweep(args.model, args.widths, depths=args.depths, config=args.config, gain_name=args.gain,
                        seed=args.seed, reference=not args.no_reference, out_dir=out_dir,
                        train_options={"mse_steps": args.mse_steps, "minimax_steps": args.minimax_steps,
                                       "restarts": args.restarts, "refit": args.refit, "jobs": _jobs(args)},
                        progress=None if args.json else (lambda line: print(line, file=sys.stderr)), engine=engine)
    if args.json:
        _emit(res.to_dict())
    else:
        print(res.table())
        if out_dir is not None:
            print(f"wrote {out_dir}/sweep.json, {out_dir}/sweep.png, the networks and certificates")
    return EXIT_OK


@command()
def cmd_train(args: argparse.Namespace) -> int:
    """Run ``verify train``: train the ReLU approximation of a model's phi_u and write the network
    file; with no ``--hidden``, grow the width (:data:`TRAIN_WIDTHS`) until the sampled sup error
    meets ``--target-epsilon`` (default :data:`TRAIN_TARGET_FRACTION` of u_bar/u_scale)."""
    from verify.errors import InputError
    from verify.model import load_model

    if args.search_rounds and not args.refit:
        raise InputError("--search-rounds: the search rounds are part of the refit; drop --no-refit or --search-rounds")
    whole = load_model(args.model, config=args.config)
    names = [i.name for i in whole.inputs] if whole.m > 1 else [whole.input_name]
    if args.input is not None and args.input not in names:
        raise InputError(f"--input: expected one of {', '.join(names)}, found {args.input!r}")
    if whole.m > 1 and args.input is None and args.out is not None:
        raise InputError(f"--out: the model has {whole.m} inputs; give --input NAME with --out (or train all into the configured files)")
    views = [v for v in whole.views() if args.input is None or v.input_name == args.input]
    summaries = [_train_input(model, args) for model in views]
    if args.json:
        _emit(summaries[0] if whole.m == 1 else {"model": whole.name, "config": whole.config, "inputs": summaries})
    return EXIT_OK


def _train_input(model: Any, args: argparse.Namespace) -> dict[str, Any]:
    """``verify train`` for one input (the model itself, or a view of a multi-input model)."""
    from verify.errors import InputError
    from verify.network import save_network

    label = f" ({model.input_name})" if model.is_view else ""
    out = check_output_file(model.network_path if args.out is None else args.out, option="--out")
    if args.hidden is not None and args.target_epsilon is not None:
        raise InputError("--target-epsilon: selects the width; it cannot be combined with --hidden")
    target = args.target_epsilon
    if target is None and args.hidden is None:
        target = TRAIN_TARGET_FRACTION * float(model.u_bar_exact / model.u_scale_exact)
    candidates = [tuple(args.hidden)] if args.hidden is not None else [(w,) for w in TRAIN_WIDTHS if w <= args.max_width]
    if not candidates:
        raise InputError(f"--max-width: expected at least {TRAIN_WIDTHS[0]}, found {args.max_width}")
    tried: list[dict[str, Any]] = []
    for hidden in candidates:
        tried.append(_train_one(model, args, hidden))
        logger.info("width %s: sampled max error %.4g", hidden, tried[-1]["sampled_max_error"])
        if not args.json:  # each width's line as soon as it is trained (the selection may take minutes)
            t = tried[-1]
            rf = t["minimax_refit"]
            extra = (f" (minimax refit: {t['sampled_max_error_before_refit']:.3e} -> {t['sampled_max_error']:.3e}, "
                     f"{rf['rounds']} exchange rounds{_search_note(rf)})") if rf else ""
            print(f"{label.strip()} width {'-'.join(map(str, t['hidden']))}: sampled max error "
                  f"{t['sampled_max_error']:.3e}{extra}, {t['seconds']:.1f} s".lstrip(), flush=True)
        if target is not None and tried[-1]["sampled_max_error"] <= target:
            break
    chosen = tried[-1] if target is None or tried[-1]["sampled_max_error"] <= target else min(tried, key=lambda t: t["sampled_max_error"])
    met = None if target is None else chosen["sampled_max_error"] <= target
    save_network(chosen["network"], out)
    lo, _ = model.workspace
    summary = {
        "network": str(out), "model": model.name, "config": model.config,
        **{k: v for k, v in chosen.items() if k != "network"},
        "target_epsilon": target, "target_met": met,
        "widths_tried": [{"hidden": t["hidden"], "sampled_max_error": t["sampled_max_error"], "seconds": t["seconds"]} for t in tried],
    }
    if model.is_view:
        summary["input"] = model.input_name
    if args.json:
        return summary
    if target is not None:
        print(f"target sampled max error {target:.3e}: " + (
            f"met at width {'-'.join(map(str, chosen['hidden']))}" if met else
            f"not met up to width {'-'.join(map(str, tried[-1]['hidden']))} (the bound on width: --max-width); "
            f"kept the best, width {'-'.join(map(str, chosen['hidden']))}"))
    from verify.network.train import MAX_GRID_POINTS

    n_eval = chosen["eval_grid_per_dim"]
    where = (f"a {n_eval}^{len(lo)} grid" if n_eval ** len(lo) <= MAX_GRID_POINTS else
             f"{MAX_GRID_POINTS} sampled points and the corners")
    print(f"wrote {out}: {', '.join(model.network_inputs)} -> {'-'.join(map(str, chosen['hidden']))} -> 1, sampled max error "
          f"{chosen['sampled_max_error']:.3e} on {where} (a lower estimate of the sup, not a bound)")
    return summary


@command()
def cmd_level(args: argparse.Namespace) -> int:
    """Run ``verify level``: the largest invariant level for a problem file (per-region QPs, MIQP or SCIP)."""
    from verify.errors import InputError
    from verify.files.jsonio import read_json
    from verify.level import (
        LevelProblem,
        check_decay,
        decay_status,
        level_miqp,
        level_qp,
    )

    path = Path(args.problem)
    problem = LevelProblem.from_dict(read_json(path, what="problem file"), source=str(path))
    decay = decay_status(problem) if args.geometric else check_decay(problem, source=str(path))
    methods = ["qp", "miqp"] if args.method == "both" else [args.method]
    results = {}
    for m in methods:
        if m == "scip":
            try:
                from verify.level.scip import level_scip, scip_available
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
    out["decay"] = dict(decay)
    if isinstance(decay.get("kappa"), str):  # the problem's exact kappa: a number and its spelling
        _with_exact(out["decay"], "kappa", decay["kappa"])
    out["geometric_only"] = not decay["holds"]
    if not decay["holds"]:
        out["warning"] = GEOMETRIC_WARNING
    if len(methods) == 2:
        a, b = results["qp"].level, results["miqp"].level
        out["methods"] = {m: r.to_dict() for m, r in results.items()}
        out["agreement_rel"] = abs(a - b) / max(abs(a), abs(b), 1e-300)
    if args.json:
        _emit(out)
    else:
        if not decay["holds"]:
            print(f"WARNING: {decay['field']}: {decay['reason']}")
            print(f"WARNING: {GEOMETRIC_WARNING}")
        act = main_res.active
        where = (f"network bound ({'+' if act.get('sign', 1) > 0 else '-'}{problem.bound:.6g})"
                 if act.get("kind") == "network"
                 else f"workspace face {act.get('input')} = {act.get('value')}")
        for m, r in results.items():
            print(f"level ({m}): {r.level:.10g}  active piece: {where if r is main_res else r.active.get('kind')}  "
                  f"witness z* = [{', '.join(f'{x:.6g}' for x in r.witness)}]  ({r.seconds:.3f} s)")
        if len(methods) == 2:
            print(f"relative difference qp vs miqp: {out['agreement_rel']:.2e}")
        if decay["holds"]:
            print(f"decay condition holds exactly for kappa = {decay['kappa']}: every E(P, c) with c <= level "
                  "is invariant under v = Kz")
        print("note: floating-point optimum, not a certificate (see `verify certify`)")
    return EXIT_OK


#: An argparse type: a finite number above 1 (usage error, exit 2, otherwise).
ratio_above_one = float_above(1.0)


#: What ``verify level --geometric`` says when K, P, kappa fail the decay condition.
GEOMETRIC_WARNING = ("this level is purely geometric (E(P, c) lies inside the constraint set); it is NOT an "
                     "invariance certificate: trajectories under v = Kz may leave E(P, c)")


@command("0 valid, 1 invalid, 2 unreadable, 3 a certificate that claims nothing.")
def cmd_check(args: argparse.Namespace) -> int:
    """Run ``verify check``: re-check a certificate with the trusted kernel."""
    from verify.check import CheckFailure, check_file
    from verify.errors import InputError

    t0 = time.perf_counter()
    try:
        with Progress("verify check") as bar:
            result = check_file(args.certificate, jobs=args.jobs, progress=bar.counter("kernel check", "leaves"))
    except CheckFailure as exc:
        if exc.link == "structure":  # not readable as a certificate: one line on stderr, exit 2
            msg = str(exc).removeprefix("structure: ")
            raise InputError(msg if str(args.certificate) in msg else f"{args.certificate}: {msg}") from None
        out = {"valid": False, "link": exc.link, "reason": str(exc), "seconds": time.perf_counter() - t0}
        if args.json:
            _emit(out)
        else:
            print(f"INVALID: {exc}")
        return EXIT_REFUTED
    result["seconds"] = time.perf_counter() - t0
    result["valid"] = result["status"] != "inconclusive"
    if result.get("system_test_points"):
        result["system_link"] = (f"tested, not proven: f, g, phi_x, phi_x_inv linearise the system at "
                                 f"{result['system_test_points']} rational points of E(P, level) and at the equilibrium")
    if args.json:
        _emit(result)
    elif result["status"] == "inconclusive":
        print("INCONCLUSIVE: the certificate claims nothing (status 'inconclusive'); nothing to check")
    elif result["status"] == "refuted":
        print("VALID REFUTATION: the certificate's counterexample re-evaluates as one")
    else:
        if "inputs" in result:  # format 3: one tree of each kind per input
            trees = ", ".join(f"{k.replace('_leaves', '').replace('_', ' ')} trees: "
                              + ", ".join(f"{name} {c}" for name, c in zip(result["inputs"], v)) + " leaves"
                              for k, v in result.items() if k.endswith("_leaves") and isinstance(v, list))
        else:
            trees = ", ".join(f"{k.replace('_leaves', '').replace('_', ' ')} tree: {v} leaves"
                              for k, v in result.items() if k.endswith("_leaves"))
        print(f"VALID: every link holds ({trees}) in {result['seconds']:.2f} s")
        if "system_link" in result:
            print(f"  system link {result['system_link']}")
    return EXIT_INCONCLUSIVE if result["status"] == "inconclusive" else EXIT_OK


@command("0 verified, 1 refuted, 3 inconclusive.")
def cmd_certify(args: argparse.Namespace) -> int:
    """Run ``verify certify``: Procedure 1 and the second pass (or the direct method), optionally writing the certificate."""
    from verify.certify.certificate import write_certificate
    from verify.certify.pipeline import certify_model
    from verify.errors import InputError, Verdict

    out = check_output_file(args.out, option="--out") if args.out is not None else None
    if args.method == "direct" and args.network:
        raise InputError("--network: the direct method certifies phi_u itself and takes no network")
    if args.rel_tol is not None and (args.method != "direct" or not args.rel_tol < 1):
        raise InputError("--rel-tol: applies to --method direct, and must be below 1" if args.method == "direct"
                         else "--rel-tol: applies to --method direct only")
    if args.max_boxes is not None and args.method != "direct":
        raise InputError("--max-boxes: applies to --method direct only")
    if args.method == "direct":
        for flag, given in (("--epsilon-target-ratio", args.epsilon_target_ratio is not None),
                            ("--time-limit", args.time_limit is not None),
                            ("--allow-model-mismatch", args.allow_model_mismatch)):
            if given:
                raise InputError(f"{flag}: applies to the network route only (the direct method has no network "
                                 "and no error bound)")
    # the stage lines stream on stdout as each stage ends (above the progress bars on stderr)
    with parallel_engine(args) as engine, Progress("certifying") as bar:
        on_line = None if args.json else bar.line
        if args.method == "direct":
            from verify.certify.direct import certify_direct_model

            outcome = certify_direct_model(args.model, config=args.config, gain_name=args.gain, engine=engine,
                                           rel_tol=1e-3 if args.rel_tol is None else args.rel_tol, on_line=on_line,
                                           max_boxes=args.max_boxes,
                                           progress=bar.stage)
        else:
            outcome = certify_model(args.model, config=args.config, gain_name=args.gain, network_path=args.network,
                                    epsilon_rule=args.epsilon_rule, progress=bar.stage, engine=engine,
                                    epsilon_target_ratio=(EPSILON_TARGET_RATIO if args.epsilon_target_ratio is None
                                                          else args.epsilon_target_ratio),
                                    time_limit=args.time_limit, allow_model_mismatch=args.allow_model_mismatch,
                                    on_line=on_line)
    if out is not None:
        write_certificate(outcome.certificate, out)
    if args.json:
        cert = outcome.certificate
        res: dict[str, Any] = {"status": outcome.status.value, "certificate": str(out) if out else None}
        _with_exact(res, "level", cert["level"])
        _with_exact(res, "epsilon", cert["epsilon"] if "epsilon" in cert else [c["epsilon"] for c in cert["constraints"]])
        res.update({"reason": cert.get("reason"), "timings": outcome.timings, "summary": cert.get("summary")})
        _emit(res)
    else:
        total = sum(outcome.timings.values())
        print(f"time: {total:.2f} s (" + ", ".join(f"{k} {v:.2f}" for k, v in outcome.timings.items()) + ")")
        if out is not None:
            print(f"wrote {out}; re-check it with: verify check {out}")
        print(f"STATUS: {outcome.status.value.upper()}")
    return {Verdict.VERIFIED: EXIT_OK, Verdict.REFUTED: EXIT_REFUTED}.get(outcome.status, EXIT_INCONCLUSIVE)


# ----------------------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    """The ``verify`` argument parser with every subcommand.

    Returns
    -------
    argparse.ArgumentParser
        A :class:`~verify.cli.common.Parser`; each subcommand sets ``func`` to its ``cmd_*`` function.
    """
    p = Parser(prog="verify", description="Certified invariant sets for flat systems with ReLU-network constraints.")
    p.add_argument("-v", "--verbose", action="count", default=0,
                   help="-v: the toolkit's INFO logs; -vv: its DEBUG logs, the solvers' logs (Pyomo, HiGHS) and "
                        "the traceback of an error")
    p.add_argument("--version", action="version", version=version_line(),
                   help="print the version (verify (flatcert) X.Y.Z) and exit")
    p.add_argument("-q", "--quiet", action="store_true", help="only errors on stderr (no progress bars)")
    p.add_argument("--progress", action="store_true", default=False,
                   help="show progress bars on stderr even when it is not a terminal (-q turns them off)")
    sub = p.add_subparsers(dest="command", metavar="SUBCOMMAND", parser_class=Parser)

    r = sub.add_parser("regions", help="full-dimensional activation regions of a network inside a box")
    r.add_argument("network", help="network file (JSON, ONNX or torch)")
    r.add_argument("--inputs", nargs="+", metavar="NAME",
                   help="the network's input names, in order, for a file that carries none (ONNX without the "
                        "'inputs' metadata property, torch files); e.g. --inputs z2 z3 v")
    r.add_argument("--lower", nargs="+", metavar="X", help="one lower bound per network input")
    r.add_argument("--upper", nargs="+", metavar="X", help="one upper bound per network input")
    add_allow_pickle(r)
    r.add_argument("--json", action="store_true", help="print one JSON object")
    r.add_argument("--list", action="store_true",
                   help="also list every region: its activation pattern, number of facets and an interior point "
                        "(with --json: under \"list\", with its affine piece)")
    r.set_defaults(func=cmd_regions)

    t = sub.add_parser("train", help="train the ReLU approximation of a model's phi_u")
    t.add_argument("model", help="shipped model name (quad1d, aircraft) or a model folder")
    t.add_argument("--config", help="named configuration of the model (workspace + network)")
    t.add_argument("--hidden", type=int_in(1, 4096), nargs="+", default=None, metavar="W",
                   help="hidden layer widths (default: selected, see --target-epsilon)")
    t.add_argument("--target-epsilon", type=positive_float, default=None, metavar="E",
                   help="without --hidden: grow the width (5, 8, 16, 32, 64) until the sampled max error is <= E "
                        "(default: 1.5%% of u_bar/u_scale)")
    t.add_argument("--max-width", type=int_in(1, 4096), default=64, help="largest width the selection tries (default 64)")
    t.add_argument("--seed", type=int_in(0, 2**32 - 1), default=0)
    t.add_argument("--mse-steps", type=int_in(0, 10**7), default=3000)
    t.add_argument("--minimax-steps", type=int_in(0, 10**7), default=4000)
    t.add_argument("--restarts", type=int_in(1, 1000), default=3)
    t.add_argument("--jobs", type=int_in(1, 256), default=None,
                   help="worker processes for the restarts (default: one per restart, at most two per core; same network)")
    t.add_argument("--no-refit", dest="refit", action="store_false",
                   help="skip the minimax refit of the output layer (Chebyshev LP with an exchange loop; on by default)")
    t.add_argument("--search-rounds", type=int_in(0, 100), default=REFIT_SEARCH_ROUNDS, metavar="K",
                   help="after the refit's sampled rounds, up to K rounds that ask the second pass's error search "
                        f"(sampling with local ascent, then MILP on at most {REFIT_SEARCH_BUDGET} boxes) for a point above the "
                        f"sampled sup and refit with it (default {REFIT_SEARCH_ROUNDS}: off; from four inputs on a sample "
                        "misses the worst points, and the rounds make the refit's sup honest, rarely smaller)")
    t.add_argument("--input", metavar="NAME", help="train only this input's network (models with several inputs; "
                                                  "default: every input, each into its configured file)")
    t.add_argument("--out", help="output file (default: the model's network file)")
    t.add_argument("--json", action="store_true", help="print one JSON object")
    t.set_defaults(func=cmd_train)

    sw = sub.add_parser("sweep", help="train and certify one network per width: how large a network is needed")
    sw.add_argument("model", help="shipped model name (quad1d, aircraft) or a model folder")
    sw.add_argument("--widths", type=int_in(1, 4096), nargs="+", required=True, metavar="W")
    sw.add_argument("--depths", type=int_in(1, 32), nargs="+", default=[1], metavar="D",
                    help="numbers of hidden layers (default: 1)")
    sw.add_argument("--config", help="named configuration of the model (workspace)")
    sw.add_argument("--gain", help="gain preset name (default: the model's default preset)")
    sw.add_argument("--seed", type=int_in(0, 2**32 - 1), default=0)
    sw.add_argument("--mse-steps", type=int_in(0, 10**7), default=3000)
    sw.add_argument("--minimax-steps", type=int_in(0, 10**7), default=4000)
    sw.add_argument("--restarts", type=int_in(1, 1000), default=3)
    sw.add_argument("--no-refit", dest="refit", action="store_false", help="skip the minimax refit")
    sw.add_argument("--jobs", type=int_in(1, 256), default=None, help="worker processes for the training restarts")
    sw.add_argument("--no-reference", action="store_true", help="skip the direct route's reference level")
    sw.add_argument("--out", help="folder for the networks, certificates, sweep.json and sweep.png")
    sw.add_argument("--json", action="store_true", help="print one JSON object")
    add_parallel_options(sw)
    sw.set_defaults(func=cmd_sweep)

    lv = sub.add_parser(
        "level", help="the largest invariant level for a problem file (a network-described constraint, no model)",
        description="The largest level c such that E(P, c) = {z : z'Pz <= c} lies in the workspace and in\n"
                    "|network| <= u_bar/u_scale - epsilon (a floating-point optimum; `verify certify` proves one).",
        epilog="A problem file (JSON) holds a certificate's keys minus level, level_upper, status, epsilon_lower, system:\n"
               "model, network, workspace, u_bar, u_scale, epsilon (taken as given), A, B, K, P, kappa.\n"
               f"Example: {LEVEL_EXAMPLE} (from the shipped certificate proofs/quad1d.json).",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    lv.add_argument("problem", help="problem JSON file")
    lv.add_argument("--method", choices=["qp", "miqp", "both", "scip"], default="qp",
                    help="per-region QPs, branch-and-bound MIQP over the big-M encoding, both (cross-check), "
                         "or SCIP on the big-M MIQP (optional: pip install 'flatcert[scip]')")
    lv.add_argument("--geometric", action="store_true",
                    help="compute the level even when K, P, kappa fail the decay condition (or kappa <= 0); the "
                         "result is then purely geometric (E(P, c) inside the constraint set), NOT an invariance "
                         "certificate, and the output says so")
    lv.add_argument("--json", action="store_true", help="print one JSON object")
    lv.set_defaults(func=cmd_level)

    ck = sub.add_parser("check", help="the independent exact checker: exit 0 only if every link holds")
    ck.add_argument("certificate", help="certificate JSON file")
    ck.add_argument("--json", action="store_true", help="print one JSON object")
    ck.add_argument("--jobs", type=int_in(1, 256), default=1,
                    help="worker processes checking the leaves of large proof trees (default 1; the verdict "
                         "does not depend on it)")
    ck.set_defaults(func=cmd_check)

    ce = sub.add_parser("certify", help="Procedure 1 plus the second pass; writes a certificate")
    ce.add_argument("model", help="shipped model name (quad1d, aircraft) or a model folder")
    ce.add_argument("--config", help="named configuration of the model (workspace + network)")
    ce.add_argument("--gain", help="gain preset name (default: the model's default preset)")
    ce.add_argument("--network", action="append",
                    help="network file (default: the configuration's network); for a model with m > 1 inputs give "
                         "it m times, in input order")
    ce.add_argument("--method", choices=["network", "direct"], default="network",
                    help="network: the paper's route (default); direct: a box tree on phi_u alone, no network (the baseline)")
    ce.add_argument("--epsilon-rule", choices=["second", "first"], default="second",
                    help="leaves of the error-bound tree: second = first-order leaves where they suffice, else "
                         "second-order kink-aware ones (default); first = first-order only (certificates before 2026-12)")
    ce.add_argument("--rel-tol", type=positive_float, default=None, metavar="R",
                    help="--method direct: target relative gap between the certified and the refuted level "
                         "(default 1e-3; below 1, smaller is tighter and slower)")
    ce.add_argument("--max-boxes", type=int_in(1, 10**9), default=None, metavar="N",
                    help=f"--method direct: the box budget of the search (default {DIRECT_MAX_BOXES}); beyond it the certified "
                         "level is valid but further from the refuted one, and the output says so")
    ce.add_argument("--epsilon-target-ratio", type=ratio_above_one, default=None, metavar="R",
                    help="refine the error-bound tree until the certified epsilon is at most R times its witness "
                         f"(default {EPSILON_TARGET_RATIO}; above 1, smaller is tighter and slower)")
    ce.add_argument("--time-limit", type=positive_float, default=None, metavar="S",
                    help="seconds shared among the stages that take a limit (default: none): a stage it stops "
                         "leaves a valid but looser error bound (the output says so) or makes the run inconclusive "
                         "(exit 3); a run stopped by it is never verified without the kernel's proof")
    ce.add_argument("--allow-model-mismatch", action="store_true",
                    help="use a network whose `model` field names another model (default: refuse, exit 2)")
    ce.add_argument("--out", help="certificate file to write")
    ce.add_argument("--json", action="store_true", help="print one JSON object")
    add_parallel_options(ce)
    ce.set_defaults(func=cmd_certify)

    from verify.cli.simulate import add_simulate_parser

    add_simulate_parser(sub)

    from verify.cli.report import add_audit_parser, add_report_parser

    add_report_parser(sub)
    add_audit_parser(sub)
    return p


def version_line() -> str:
    """What ``verify --version`` prints.

    Returns
    -------
    str
        ``verify (flatcert) X.Y.Z``, the version from :data:`verify.__version__`.
    """
    from verify import __version__

    return f"verify (flatcert) {__version__}"


#: The example problem file named by ``verify level --help`` (relative to the repository).
LEVEL_EXAMPLE = "examples/level/quad1d_problem.json"


def configure_logging(verbose: int, quiet: bool) -> None:
    """``-q``: errors only; default: warnings; ``-v``: the toolkit's INFO (the ``verify`` loggers);
    ``-vv``: the toolkit's DEBUG and the solvers' logs (:data:`SOLVER_LOGGERS`), which stay at WARNING
    (ERROR with ``-q``) otherwise."""
    if quiet:
        level, solver = logging.ERROR, logging.ERROR
    else:
        level = (logging.WARNING, logging.INFO, logging.DEBUG)[min(verbose, 2)]
        solver = logging.DEBUG if verbose >= 2 else logging.WARNING
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("verify").setLevel(level)
    for name in SOLVER_LOGGERS:
        logging.getLogger(name).setLevel(solver)


def _stdout_closed() -> int:
    """stdout was closed by its reader (``| head``): point it at /dev/null so that the interpreter's
    final flush does not raise again, and end quietly."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # not a real file (e.g. captured by a test)
        pass
    return EXIT_STDOUT_CLOSED


def _run(args: argparse.Namespace) -> int:
    """Run the subcommand; every error becomes one line on stderr and an exit code."""
    show_traceback = args.verbose >= 2 and not args.quiet
    try:
        return int(args.func(args))
    except BrokenPipeError:
        raise
    except VerifyError as exc:  # SolverError: inconclusive (3); CertificateRejected: 1; else bad input (2)
        if show_traceback:
            traceback.print_exc()
        kind = "inconclusive" if isinstance(exc, SolverError) else "error"
        sys.stderr.write(f"verify {args.command}: {kind}: {first_line(exc)}\n")
        return exit_code(exc)
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        return 130
    except Exception as exc:  # noqa: BLE001 - the last resort: a bug, not the user's input
        if show_traceback:
            traceback.print_exc()
        hint = "" if show_traceback else "; run with -vv for the traceback"
        sys.stderr.write(f"verify {args.command}: internal error ({type(exc).__name__}: {first_line(exc)}){hint}\n")
        return EXIT_BAD_INPUT


def main(argv: Sequence[str] | None = None) -> int:
    """The ``verify`` command; returns the exit code (contracts section 5, and
    :data:`EXIT_STDOUT_CLOSED` when stdout is closed before the output is written)."""
    loggers = [logging.getLogger(name) for name in ("verify", *SOLVER_LOGGERS)]
    saved = [lg.level for lg in loggers]  # restored on return: main() is also called in-process
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help(sys.stderr)
            return EXIT_BAD_INPUT
        configure_logging(args.verbose, args.quiet)
        set_progress_mode("off" if args.quiet else "on" if args.progress else "auto")
        code = _run(args)
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's shutdown
        return code
    except BrokenPipeError:
        return _stdout_closed()
    finally:
        for lg, lvl in zip(loggers, saved):
            lg.setLevel(lvl)
