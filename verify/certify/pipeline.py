"""Procedure 1 end to end, made sound: ``verify certify MODEL``.

1. load the model (and configuration), the network and the gain (validated exactly);
2. certify epsilon on the workspace (box tree with rigorous enclosures) and find a witness;
3. compute the level for the certified epsilon by per-region QPs and, independently, by the
   branch-and-bound MIQP; they must agree;
4. back the level off by :data:`verify.certify.certificate.LEVEL_BACKOFF` and build the inclusion proof;
5. second pass: an independent MILP counterexample search for the inclusion (when available);
6. assemble the certificate and run the trusted kernel on the exact JSON that will be written:
   the status is ``"verified"`` only if the kernel accepts it.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from verify.certify.certificate import LEVEL_BACKOFF, UPPER_SCALE, assemble, level_upper_witness, point_str, round_decimal
from verify.certify.outcome import (
    BACKOFFS,
    LEVEL_AGREEMENT_RTOL,
    MISMATCH_HINT_CLI,
    MISMATCH_HINT_PYTHON,
    CertifyOutcome,
    epsilon_progress,
    kernel_progress,
    second_pass,
    check_trained_for,
    kernel_decides,
    check_network_inputs,
    kernel_jobs,
    stage_lines,
)
from verify.errors import InputError, SolverError, Verdict
from verify.gains import Gain, load_model_and_gain, validate_gain
from verify.numeric.defaults import EPSILON_TARGET_RATIO
from verify.parallel import Engine

if TYPE_CHECKING:  # pragma: no cover
    from verify.model import FlatModel
    from verify.network import ReluNetwork

logger = logging.getLogger(__name__)

__all__ = ["certify_model", "certify_objects"]


def _drop_witness(cert: dict[str, Any], exc: Exception) -> None:
    # the witnesses are informative; drop the one that does not re-evaluate exactly
    logger.warning("dropping a witness the kernel rejects: %s", exc)
    cert["level_upper"] = None if "level_upper" in str(exc) else cert["level_upper"]
    cert["epsilon_lower"] = None if "epsilon_lower" in str(exc) else cert["epsilon_lower"]


def certify_model(
    model_name: str,
    *,
    config: str | None = None,
    gain_name: str | None = None,
    network_path: str | Sequence[str] | None = None,
    epsilon_target_ratio: float = EPSILON_TARGET_RATIO,
    epsilon_rule: Literal["first", "second"] = "second",
    time_limit: float | None = None,
    progress: Callable[[str, float], None] | None = None,
    engine: Engine | None = None,
    on_line: Callable[[str], None] | None = None,
    allow_model_mismatch: bool = False,
) -> CertifyOutcome:
    """``verify certify MODEL``: load the model, its gain and its network file(s), then
    :func:`certify_objects`.

    Parameters
    ----------
    model_name : str
        A shipped model name or a model folder (:func:`verify.model.load_model`).
    config : str, optional
        The model's named configuration (workspace and network file).
    gain_name : str, optional
        A preset of the model's ``gains.toml`` (default: the file's default).
    network_path : str or sequence of str, optional
        The network file (one per input for m > 1 inputs); default: the configured file(s).
    epsilon_target_ratio, epsilon_rule, time_limit, progress, engine, on_line, allow_model_mismatch
        As for :func:`certify_objects`.

    Returns
    -------
    CertifyOutcome
        Never raises on a failed proof (the status says so).

    Raises
    ------
    verify.errors.VerifyError
        Bad input (one line naming the file and field), e.g. a network file trained for another
        model (unless ``allow_model_mismatch``).
    """
    from verify.network import load_network

    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    model, gain = load_model_and_gain(model_name, config=config, gain_name=gain_name)
    common: dict[str, Any] = dict(epsilon_target_ratio=epsilon_target_ratio, epsilon_rule=epsilon_rule,
                                  time_limit=time_limit, progress=progress, engine=engine, on_line=on_line,
                                  allow_model_mismatch=allow_model_mismatch, timings=timings)
    if model.m > 1 or model.spec.multi_syntax:  # format 3 (also one input written with [[inputs]])
        from verify.certify.multi import certify_multi

        timings["load"] = time.perf_counter() - t0
        paths = None if not network_path else ([network_path] if isinstance(network_path, str) else list(network_path))
        return certify_multi(model, gain, network_paths=paths, **common)
    if network_path is not None and not isinstance(network_path, str):
        if len(network_path) != 1:
            raise InputError(f"--network: expected one file (the model has one input), found {len(network_path)}")
        network_path = network_path[0]
    net_path = Path(network_path) if network_path else model.network_path
    if not net_path.is_file():
        raise InputError(f"{net_path}: no network file; run `verify train {model.name}` first")
    net = load_network(net_path, inputs=model.network_inputs)
    timings["load"] = time.perf_counter() - t0
    return certify_objects(model, net, gain, network_sources=[str(net_path)], mismatch_hint=MISMATCH_HINT_CLI, **common)


def certify_objects(
    model: FlatModel,
    networks: ReluNetwork | Sequence[ReluNetwork],
    gain: Gain,
    *,
    epsilon_target_ratio: float = EPSILON_TARGET_RATIO,
    epsilon_rule: Literal["first", "second"] = "second",
    time_limit: float | None = None,
    progress: Callable[[str, float], None] | None = None,
    engine: Engine | None = None,
    on_line: Callable[[str], None] | None = None,
    allow_model_mismatch: bool = False,
    network_sources: Sequence[str] | None = None,
    mismatch_hint: str = MISMATCH_HINT_PYTHON,
    timings: dict[str, float] | None = None,
) -> CertifyOutcome:
    """Procedure 1 and the second pass on objects: a validated model, its network(s) and a gain
    (the module docstring); the work behind :func:`certify_model` and :func:`verify.certify`.

    Parameters
    ----------
    model : FlatModel
        The model (loaded or defined in Python; its load-time checks passed).
    networks : ReluNetwork or sequence of ReluNetwork
        The network, or one per input for a model with m > 1 inputs (or written with ``[[inputs]]``);
        each takes the model's ``network_inputs`` in order.
    gain : Gain
        A gain validated for the model's (A, B) (checked again here, exactly).
    epsilon_target_ratio : float
        Stop refining the error bound once certified/witness is at most this ratio (default
        :data:`verify.numeric.defaults.EPSILON_TARGET_RATIO`).
    epsilon_rule : {"first", "second"}
        The leaf rule of the error-bound tree (:func:`verify.epsilon.certify_epsilon`'s ``rule``).
    time_limit : float, optional
        Seconds shared among the stages that take a limit (None: none).
    progress : callable(str, float) -> None, optional
        Called with a stage name and the fraction done.
    engine : Engine, optional
        Runs the tree-shaped stages (:mod:`verify.parallel`; default in process): the certificate is
        the same on any engine.
    on_line : callable(str) -> None, optional
        Called with each stage line as it is appended (the outcome's ``lines`` hold them all).
    allow_model_mismatch : bool
        Use a network whose metadata ``model`` names another model (a warning and a line);
        default False: refused.
    network_sources : sequence of str, optional
        Where each network came from (a file), for messages and lines; default: in memory.
    mismatch_hint : str
        How a refused mismatch says it can be overridden (the CLI names its flag).
    timings : dict, optional
        Seconds per stage measured before (e.g. ``load``); the stages' are added to it.

    Returns
    -------
    CertifyOutcome
        ``"verified"`` only if the trusted kernel accepts the certificate; never raises on a failed
        proof (the status says so).

    Raises
    ------
    verify.errors.VerifyError
        Bad input: a network with other inputs than the model's network inputs, the wrong number of
        networks, a network trained for another model (unless ``allow_model_mismatch``), a gain of
        other dimensions or one that fails exact validation, epsilon >= u_bar/u_scale.
    """
    from verify.model import FlatModel
    from verify.network import ReluNetwork

    if not isinstance(model, FlatModel):
        raise InputError(f"model: expected a FlatModel, found {type(model).__name__}")
    if not isinstance(gain, Gain):
        raise InputError(f"gain: expected a Gain, found {type(gain).__name__}")
    if model.is_view:
        raise InputError("model: expected a whole model, found the single-input view of one (certify the model itself)")
    nets = [networks] if isinstance(networks, ReluNetwork) else list(networks)
    for j, net in enumerate(nets):
        if not isinstance(net, ReluNetwork):
            raise InputError(f"networks[{j}]: expected a ReluNetwork, found {type(net).__name__}")
    if network_sources is not None and len(network_sources) != len(nets):
        raise InputError(f"network_sources: expected {len(nets)} (one per network), found {len(network_sources)}")
    validate_gain(model.A, model.B, gain)
    timings = {} if timings is None else timings
    if model.m > 1 or model.spec.multi_syntax:
        from verify.certify.multi import certify_multi

        return certify_multi(model, gain, networks=nets, network_sources=network_sources,
                             epsilon_target_ratio=epsilon_target_ratio, epsilon_rule=epsilon_rule,
                             time_limit=time_limit, progress=progress, timings=timings, engine=engine,
                             on_line=on_line, allow_model_mismatch=allow_model_mismatch, mismatch_hint=mismatch_hint)
    if len(nets) != 1:
        raise InputError(f"networks: expected one network (the model has one input), found {len(nets)}")
    return _certify_single(model, nets[0], gain, source=None if network_sources is None else network_sources[0],
                           epsilon_target_ratio=epsilon_target_ratio, epsilon_rule=epsilon_rule, time_limit=time_limit,
                           progress=progress, engine=engine, lines=stage_lines(None, on_line),
                           allow_model_mismatch=allow_model_mismatch, mismatch_hint=mismatch_hint, timings=timings)


def _certify_single(
    model: FlatModel,
    net: ReluNetwork,
    gain: Gain,
    *,
    source: str | None,
    epsilon_target_ratio: float,
    epsilon_rule: Literal["first", "second"],
    time_limit: float | None,
    progress: Callable[[str, float], None] | None,
    engine: Engine | None,
    lines: list[str],
    allow_model_mismatch: bool,
    mismatch_hint: str,
    timings: dict[str, float],
) -> CertifyOutcome:
    """The single-input pipeline (the module docstring), on validated objects."""
    from verify.epsilon import certify_epsilon
    from verify.level import LevelProblem, level_miqp, level_qp
    from verify.level.proof import ProofError, build_inclusion_tree

    label = source if source is not None else "network"
    check_network_inputs(model, net, label)
    warning = check_trained_for(net, model, label, allow=allow_model_mismatch, hint=mismatch_hint)
    origin = f"from {Path(source).name}" if source is not None else "(in memory)"
    lines.append(f"model {model.name}" + (f" (config {model.config})" if model.config else "") +
                 f", network {net.n_inputs}-{'-'.join(map(str, net.hidden_sizes))}-1 {origin}, gain {gain.name} ({gain.kind})")
    if warning is not None:
        lines.append(warning)

    # -- epsilon -------------------------------------------------------------------------------
    t = time.perf_counter()
    eps_kwargs: dict[str, Any] = {} if time_limit is None else {"time_limit": max(time_limit / 2, 1e-3)}
    eps = certify_epsilon(model, net, target_ratio=epsilon_target_ratio, rule=epsilon_rule, **eps_kwargs, engine=engine,
                          progress=None if progress is None else epsilon_progress(progress, "epsilon", epsilon_target_ratio))
    timings["epsilon"] = time.perf_counter() - t
    lines.append(f"epsilon certified <= {eps.epsilon} (witness {eps.lower:.6g}, ratio {eps.ratio:.4f}, "
                 f"{eps.leaves} boxes, {eps.status})")
    lo_f, hi_f = model.workspace
    eps_f = float(Fraction(eps.epsilon))
    u_ratio = model.u_bar / model.u_scale
    if eps_f >= u_ratio:
        raise InputError(f"epsilon: certified bound {eps.epsilon} >= u_bar/u_scale = {u_ratio}: nothing to certify")
    problem = LevelProblem(network=net, lower=lo_f, upper=hi_f, A=model.A, B=model.B, K=gain.K, P=gain.P,
                           kappa=gain.kappa, epsilon=eps_f, u_bar=model.u_bar, u_scale=model.u_scale, model=model.name)

    # -- level, two methods ----------------------------------------------------------------------
    try:
        t = time.perf_counter()
        lq = level_qp(problem)
        timings["level_qp"] = time.perf_counter() - t
        t = time.perf_counter()
        lm = level_miqp(problem, time_limit=None if time_limit is None else max(time_limit / 4, 1e-3))
        timings["level_miqp"] = time.perf_counter() - t
    except SolverError as exc:
        reason: str | None = f"level not computed: {exc}"
        lines.append(f"status inconclusive ({reason})")
        cert = assemble(model=model, network=net, gain=gain, workspace=model.workspace_exact, epsilon=eps.epsilon,
                        epsilon_lower=None, level="0", level_upper=None, status=Verdict.INCONCLUSIVE.value,
                        proof={}, summary={"epsilon_certificate": {k: v for k, v in eps.to_dict().items() if k not in ("tree", "seconds")}},
                        reason=reason)
        return CertifyOutcome(certificate=cert, status=Verdict.INCONCLUSIVE, lines=tuple(lines), timings=timings)
    rel = abs(lq.level - lm.level) / max(lq.level, lm.level, 1e-300)
    act = lq.active
    where = (f"network bound (sign {act['sign']:+d})" if act.get("kind") == "network"
             else f"workspace face {act.get('input')} = {act.get('value')}")
    lines.append(f"level {lq.level:.10g} (qp) / {lm.level:.10g} (miqp), relative difference {rel:.1e}; active piece: {where}")
    summary: dict[str, Any] = {
        "level_qp": lq.level,
        "level_miqp": lm.level,
        "methods_relative_difference": rel,
        "active_piece": dict(act),
        "regions": lq.stats.get("regions"),
        "epsilon_certificate": {k: v for k, v in eps.to_dict().items() if k not in ("tree", "seconds")},
        "tightened_bound": problem.bound,
        "gain_notes": list(gain.notes),
    }
    if eps.status != "target_met":
        lines.append(f"note: epsilon refinement stopped at ratio {eps.ratio:.4f} ({eps.status}); the bound is valid but looser")
    status = Verdict.VERIFIED
    reason = None
    if rel > LEVEL_AGREEMENT_RTOL:
        status, reason = Verdict.INCONCLUSIVE, f"the two level methods disagree (relative difference {rel:.2e})"
    level_val = min(lq.level, lm.level)

    # -- the inclusion proof -------------------------------------------------------------------------
    # The level is backed off from the computed optimum so that floating-point multipliers prove it
    # exactly; on badly scaled problems the solvers' optimum can be off by more than the default
    # back-off, so larger back-offs are tried (each is a smaller, still valid claim) and recorded.
    t = time.perf_counter()
    proof: dict[str, Any] = {"epsilon_tree": list(eps.tree)}
    level_str = round_decimal(level_val * (1 - LEVEL_BACKOFF), 12, up=False)
    for backoff in BACKOFFS:
        level_str = round_decimal(level_val * (1 - backoff), 12, up=False)
        try:
            tree = build_inclusion_tree(problem, float(Fraction(level_str)), engine=engine,
                                        progress=None if progress is None else (lambda f: progress("inclusion proof", f)))
        except ProofError as exc:
            reason = str(exc)
            continue
        except SolverError as exc:
            status, reason = Verdict.INCONCLUSIVE, str(exc)
            break
        proof["inclusion_tree"] = tree.nodes
        summary["inclusion_tree"] = {"leaves": tree.leaves, "full_leaves": tree.full_leaves}
        summary["level_backoff"] = backoff
        if status == Verdict.VERIFIED:
            reason = None
        break
    else:
        status = Verdict.INCONCLUSIVE
    timings["inclusion_proof"] = time.perf_counter() - t

    # -- second pass: independent counterexample searches (opinions; the proof is the kernel's) --------
    counterexample = None
    search, _ = second_pass(problem, model, net, eps.epsilon_float, level_str,
                            time_limit=None if time_limit is None else time_limit / 4, progress=progress,
                            timings=timings, lines=lines, into=summary)
    if search.status == "refuted" and search.point is not None:
        status, reason = Verdict.REFUTED, f"the second pass found a point of E(P, level) violating {search.violation}"
        counterexample = {"kind": "inclusion", "point": point_str(np.asarray(search.point)), "violation": search.violation}

    # -- the witnesses ------------------------------------------------------------------------------
    zs = lq.witness * (1 + UPPER_SCALE)
    level_upper = level_upper_witness(zs, gain.P)
    eps_lower = eps.epsilon_lower()
    if status == Verdict.INCONCLUSIVE and reason is None:
        reason = "unknown"
    cert = assemble(model=model, network=net, gain=gain, workspace=model.workspace_exact, epsilon=eps.epsilon,
                    epsilon_lower=eps_lower, level=level_str, level_upper=level_upper, status=status.value,
                    proof=proof, summary=summary, reason=reason, counterexample=counterexample)
    # -- the kernel decides --------------------------------------------------------------------------
    t = time.perf_counter()
    status, reason = kernel_decides(cert, status, reason, _drop_witness, kernel_jobs(engine),
                                    progress=None if progress is None else kernel_progress(progress))
    timings["kernel_check"] = time.perf_counter() - t
    lines.append(f"level certified: {level_str}; status {status.value}" + (f" ({reason})" if reason else ""))
    return CertifyOutcome(certificate=cert, status=status, lines=tuple(lines), timings=timings)
