"""``verify simulate``: the closed-loop simulation subcommand (wired into :mod:`verify.cli.app`).

``verify simulate MODEL --controller clf|erg|fmpc|qmpc|nominal (--case 1|2 | --x0 X ...) [--gain NAME]
[--json [--trajectories] [--trace]] [--dt S] [--t-final S] [--certificate F] [--horizon N] [--step H]``

``--json`` prints the summary (model, controller, case, settings, constraint check, convergence,
compute time, peak input, ...); the trajectories ``t``, ``x``, ``u`` come last and only with
``--trajectories`` (``--trace`` adds the per-step diagnostics, and the trajectories they belong to).

Any model, with m >= 1 inputs (docs/multi_input.md): ``--x0`` gives the initial state (n numbers),
``--case`` a paper scenario where the model defines them (Quad1D). ``--gain NAME`` picks the CLF
controller's desired-input gain (default: the preset ``lqr`` if the model has one, else its default
preset). ``nominal`` is the certified linearising feedback u = phi_u(z, Kz) itself.

Exit codes (contracts section 5): 0 ran within the input bound; 1 the certificate is rejected by the
trusted kernel (one line on stderr naming the file and the failed link; nothing on stdout), or the
simulated inputs violate ``|u| <= u_bar`` (the output says so: ``"constraint_ok": false``; with m > 1 inputs every |u_j| <= u_bar_j); 2 bad input;
3 the controller is not applicable from this state or with this certificate (``"applicable": false``
and the reason; e.g. a certificate the kernel finds inconclusive or refuted).

The certificate's status is the kernel's verdict: every certificate is checked by
:meth:`verify.control.base.CertificateData.load` before a controller is built on it.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from typing import Any

from verify.cli.common import (EXIT_BAD_INPUT, EXIT_NOT_APPLICABLE, EXIT_OK, EXIT_REFUTED, Parser, Progress, emit_json,
                               exact_number_fields, int_in, positive_float)

__all__ = ["add_simulate_parser", "cmd_simulate", "main"]

#: Largest number of simulation steps (t_final / dt); every step's state is allocated up front.
MAX_STEPS = 1_000_000
#: Largest MPC horizon (intervals) accepted on the command line.
MAX_HORIZON = 10_000


def add_simulate_parser(sub: Any) -> argparse.ArgumentParser:
    """Add the ``simulate`` subparser to ``sub`` (an argparse subparsers object)."""
    from verify.control.constants import CONTROLLERS, DEFAULT_DT, DEFAULT_MPC_STEP, DEFAULT_T_FINAL

    s = sub.add_parser(
        "simulate", help="closed-loop simulation on the true nonlinear plant, with controller timing",
        description="Closed-loop simulation (zero-order hold, true nonlinear plant integrated by DOP853) "
                    "with the controller time per step (time.perf_counter, plant excluded).",
    )
    s.add_argument("model", help="shipped model name (quad1d, arm2, ...) or a model folder")
    s.add_argument("--controller", required=True, choices=CONTROLLERS,
                   help="CLF-QP, reference governor, flatness MPC, quasi-infinite MPC, or the certified linearising "
                        "feedback phi_u(z, Kz) (nominal)")
    s.add_argument("--case", type=int, choices=(1, 2), help="paper scenario (quad1d): x(0) of case 1 or 2")
    s.add_argument("--x0", nargs="+", type=float, metavar="X", help="initial state (n numbers) instead of --case")
    s.add_argument("--gain", metavar="NAME", help="clf: the desired-input gain u_d = phi_u(z, K z), a preset of the "
                        "model's gains.toml (default: 'lqr' if defined, else the default preset)")
    s.add_argument("--dt", type=positive_float, default=DEFAULT_DT, help=f"sample (zero-order-hold) period in s (default {DEFAULT_DT})")
    s.add_argument("--t-final", type=positive_float, default=None,
                   help="final time in s (default: " + ", ".join(f"case {k}: {v:g}" for k, v in DEFAULT_T_FINAL.items()) + ")")
    s.add_argument("--certificate", metavar="F", help="certificate file, checked by the trusted kernel before use (default: proofs/MODEL.json; "
                        "FMPC: proofs/MODEL_fmpc.json; qMPC uses none)")
    s.add_argument("--horizon", type=int_in(1, MAX_HORIZON), metavar="N", help="MPC intervals (default: shortest feasible from x(0) plus a margin)")
    s.add_argument("--step", type=positive_float, default=DEFAULT_MPC_STEP, help=f"MPC prediction interval in s (default {DEFAULT_MPC_STEP})")
    s.add_argument("--trajectories", action="store_true",
                   help="with --json: also the sample times t, states x and inputs u of every step (after the summary)")
    s.add_argument("--trace", action="store_true",
                   help="with --json: also the per-step controller diagnostics (implies --trajectories)")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.set_defaults(func=cmd_simulate)
    return s


def _emit(obj: dict[str, Any]) -> None:
    emit_json(obj, indent=1, allow_nan=False)


def _finite(obj: Any) -> Any:
    """NaN/inf (not JSON) as null."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


#: Settings the controllers record as exact strings (the certificate's level and kappa): printed by
#: the JSON rule of :mod:`verify.cli.app`, a number and ``<key>_exact``.
EXACT_SETTINGS = ("level", "terminal_level", "kappa")


def _exact_settings(settings: dict[str, Any]) -> dict[str, Any]:
    """``settings`` with each exact string of :data:`EXACT_SETTINGS` (also in its ``certificate``
    record) as a float beside its ``_exact`` spelling; everything else unchanged."""

    out: dict[str, Any] = {}
    for key, value in settings.items():
        if key in EXACT_SETTINGS and isinstance(value, str):
            out[key], out[f"{key}_exact"] = exact_number_fields(value, keep_spelling=False)
        elif key == "certificate" and isinstance(value, dict):
            out[key] = _exact_settings(value)
        else:
            out[key] = value
    return out


def _insert_after(d: dict[str, Any], after: str, key: str, value: Any) -> dict[str, Any]:
    """A copy of ``d`` with ``key: value`` placed right after the key ``after`` (at the end if absent)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        out[k] = v
        if k == after:
            out[key] = value
    out.setdefault(key, value)
    return out


def cmd_simulate(args: argparse.Namespace) -> int:
    """Run ``verify simulate``; returns the exit code."""
    from verify.errors import InputError
    from verify.model import load_model
    from verify.control.base import NotApplicableError
    from verify.control.constants import DEFAULT_T_FINAL
    from verify.control.simulate import run

    if args.case is None and args.x0 is None:
        raise InputError("simulate: give --case 1|2 or --x0")
    t_final = args.t_final if args.t_final is not None else DEFAULT_T_FINAL.get(args.case, max(DEFAULT_T_FINAL.values()))
    if t_final / args.dt > MAX_STEPS:  # memory for every step is allocated up front: refuse, do not hang
        raise InputError(f"--dt {args.dt:g}, --t-final {t_final:g}: {t_final / args.dt:.3g} steps, more than the "
                         f"limit of {MAX_STEPS}")
    model = load_model(args.model)
    x0 = tuple(args.x0) if args.x0 is not None else None
    if x0 is not None and (len(x0) != model.n or not all(math.isfinite(v) for v in x0)):
        raise InputError(f"--x0: expected {model.n} finite numbers ({', '.join(model.state_names)}), found {list(x0)}")
    label = f"simulate {args.controller}" + (f" case {args.case}" if args.case else "")
    try:
        with Progress(label) as bar:
            res = run(model, args.controller, case=args.case if x0 is None else None, x0=x0, dt=args.dt,
                      t_final=args.t_final, certificate=args.certificate, horizon=args.horizon,
                      step=args.step, progress=bar, gain=args.gain)
    except NotApplicableError as exc:
        out = {"model": model.name, "controller": args.controller, "case": args.case, "applicable": False,
               "reason": exc.reason}
        if args.json:
            _emit(out)
        else:
            print(f"{args.controller}: not applicable: {exc.reason}")
        return EXIT_NOT_APPLICABLE
    full = res.to_dict(include_trace=bool(args.trace), include_trajectories=bool(args.trajectories or args.trace))
    full["settings"] = _exact_settings(full["settings"])

    exact_bounds = [model.for_input(j).u_bar_exact for j in range(model.m)]  # the model's exact u_bar
    full = dict(_insert_after(full, "u_bar", "u_bar_exact",
                              exact_number_fields(exact_bounds[0] if res.m == 1 else exact_bounds)[1]))
    d = {"model": model.name, "controller": args.controller, "case": args.case if x0 is None else None, **full}
    code = EXIT_OK if res.constraint_ok else EXIT_REFUTED
    if res.m > 1:
        bound = ", ".join(f"|{nm}| <= {b:g}" for nm, b in zip(res.inputs, res.u_bar))
        peak = ", ".join(f"|{nm}| {v:.6g}" for nm, v in zip(res.inputs, d["max_abs_u"]))
    else:
        bound, peak = f"|u| <= {res.u_bar:g}", f"|u| {d['max_abs_u']:.6g}"
    if not res.constraint_ok:
        what = f"|u| > {res.u_bar:g}" if res.m == 1 else f"not all of {bound}"
        sys.stderr.write(f"verify simulate: input bound violated: {what} at {d['violations']} of "
                         f"{d['steps']} steps (max {peak})\n")
    if args.json:
        _emit(_finite(d))
        return code
    c = d["compute_ms"]
    st = d["settings"]
    horizon = f", horizon N = {st['horizon_steps']} x {st['prediction_step_s']:g} s" if "horizon_steps" in st else ""
    print(f"{args.controller} on {model.name}" + (f" case {args.case}" if d["case"] else
                                                   f" from x0 = [{', '.join(f'{v:g}' for v in x0 or ())}]")
          + f": {d['steps']} steps of {res.dt:g} s{horizon}")
    print(f"  compute time per step: mean {c['mean']:.4f} ms, max {c['max']:.4f} ms (first {c['first']:.4f} ms)")
    print(f"  constraint {bound}: {'ok' if res.constraint_ok else 'VIOLATED'} (max {peak})")
    print(f"  converged (||x(T)||inf <= 0.05 ||x(0)||inf): {'yes' if res.converged else 'no'} "
          f"(||x(T)||inf = {d['final_inf_norm']:.3g})")
    return code


def main(argv: Sequence[str] | None = None) -> int:
    """Stand-alone entry (``python -m verify.cli.simulate MODEL ...``), with the exit-code mapping of
    :func:`verify.cli.app.main`; used by the tests until ``simulate`` is wired into :mod:`verify.cli.app`."""
    from verify.errors import CertificateRejected, SolverError, VerifyError

    p = Parser(prog="verify")
    sub = p.add_subparsers(dest="command", parser_class=Parser)
    add_simulate_parser(sub)
    args = p.parse_args(["simulate", *(sys.argv[1:] if argv is None else list(argv))])
    try:
        return int(args.func(args))
    except SolverError as exc:
        sys.stderr.write(f"verify simulate: inconclusive: {str(exc).splitlines()[0]}\n")
        return EXIT_NOT_APPLICABLE
    except CertificateRejected as exc:
        sys.stderr.write(f"verify simulate: error: {str(exc).splitlines()[0]}\n")
        return EXIT_REFUTED
    except VerifyError as exc:
        sys.stderr.write(f"verify simulate: error: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}\n")
        return EXIT_BAD_INPUT


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
