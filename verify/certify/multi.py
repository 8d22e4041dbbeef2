"""The pipeline for models with m > 1 inputs (issue 13; the design: ``docs/multi_input.md``).

One network per input. The tightened set is the intersection of the per-input sets, so its
complement is the union of theirs and the exact level is the least of the per-input levels:
every stage of :func:`verify.certify.pipeline.certify_model` runs once per input on the
single-input view of the model (:meth:`verify.model.FlatModel.for_input`) with the whole gain
(K is m x n; the network input map T has row j of K for the flat input v_j):

1. per input: the certified epsilon_j (box tree) and its witness;
2. per input: the level by per-region QPs and by the MIQP (they must agree), then the least;
3. the common level backed off, and one inclusion proof per input at that level;
4. per input: the second-pass MILP searches (inclusion and error bound);
5. a ``flatcert-certificate/3`` certificate, which the trusted kernel checks before any verdict.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, Sequence

import numpy as np

from verify import __version__
from verify.certify.certificate import LEVEL_BACKOFF, UPPER_SCALE, attach_outcome, level_upper_witness, matrix_str, point_str, round_decimal
from verify.certify.outcome import (
    BACKOFFS,
    LEVEL_AGREEMENT_RTOL,
    MISMATCH_HINT_CLI,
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
from verify.epsilon.claim import NETWORK_CLAIM_KEYS, SYSTEM_INFORMATIONAL
from verify.errors import InputError, SolverError, Verdict
from verify.numeric.defaults import EPSILON_TARGET_RATIO
from verify.numeric.exact import exact_str
from verify.parallel import Engine

if TYPE_CHECKING:  # pragma: no cover
    from verify.gains import Gain
    from verify.model import FlatModel
    from verify.network import ReluNetwork

logger = logging.getLogger(__name__)

FORMAT_3 = "flatcert-certificate/3"


@dataclass
class _Input:
    """The per-input state of a run."""

    view: FlatModel
    net: ReluNetwork
    path: Path | None
    eps: Any = None
    problem: Any = None
    lq: Any = None
    lm: Any = None
    tree: Any = None


def load_networks(model: FlatModel, network_paths: Sequence[str] | None) -> list[tuple[FlatModel, ReluNetwork, Path]]:
    """Every input's view, network and file (``network_paths`` overrides the configured files).

    Parameters
    ----------
    model : FlatModel
        The whole model.
    network_paths : sequence of str, optional
        One file per input, in order; default: the configured files.

    Returns
    -------
    list of (FlatModel, ReluNetwork, Path)
        Per input: its single-input view, its network (inputs checked) and its file.

    Raises
    ------
    InputError
        The wrong number of files, a missing file, a network with other inputs.
    """
    from verify.network import load_network

    views = model.views()
    if network_paths is not None and len(network_paths) != len(views):
        raise InputError(f"--network: expected {len(views)} files (one per input: "
                         f"{', '.join(i.name for i in model.inputs)}), found {len(network_paths)}")
    out = []
    for j, view in enumerate(views):
        path = Path(network_paths[j]) if network_paths is not None else view.network_path
        if not path.is_file():
            raise InputError(f"{path}: no network file for input {view.input_name}; run `verify train {model.name}` first")
        net = load_network(path, inputs=model.network_inputs)
        check_network_inputs(model, net, str(path))
        out.append((view, net, path))
    return out


def system_claim(model: FlatModel) -> tuple[dict[str, Any], dict[str, Any]]:
    """The certificate's ``system`` (what the kernel reads) and its informational part."""
    system = model.to_dict()
    info = {k: system.pop(k) for k in SYSTEM_INFORMATIONAL if k in system}
    info["networks"] = [i.pop("network") for i in system["inputs"]]
    return system, info


def assemble_multi(*, model: FlatModel | None, gain: Gain, inputs: Sequence[dict[str, Any]],
                   workspace: tuple[Sequence[Fraction], Sequence[Fraction]], level: str,
                   level_upper: dict[str, Any] | None, status: str, summary: dict[str, Any],
                   counterexample: dict[str, Any] | None = None, reason: str | None = None,
                   relative_degrees: Sequence[int]) -> dict[str, Any]:
    """A format-3 certificate. ``inputs[j]``: ``name, network (ReluNetwork), u_bar, u_scale`` (exact),
    ``epsilon`` (str), ``epsilon_lower``, ``proof``."""
    from verify.model import block_brunovsky

    A, B = block_brunovsky(relative_degrees)
    info: dict[str, Any] = dict(summary)
    info["gain"] = {"name": gain.name, "kind": gain.kind, "objective": gain.objective, "notes": list(gain.notes)}
    info["tools"] = {"flatcert": __version__}
    system = None
    if model is not None:
        system, sys_info = system_claim(model)
        info["system"] = sys_info
    constraints = []
    nets_info = []
    for c in inputs:
        full = c["network"].to_dict()
        nets_info.append({k: v for k, v in full.items() if k not in NETWORK_CLAIM_KEYS and k != "training"})
        constraints.append({
            "input": c["name"],
            "network": {k: full[k] for k in NETWORK_CLAIM_KEYS if k in full},
            "u_bar": exact_str(c["u_bar"]),
            "u_scale": exact_str(c["u_scale"]),
            "epsilon": c["epsilon"],
            "epsilon_lower": c["epsilon_lower"],
            "proof": dict(c["proof"]),
        })
    if any(nets_info):
        info["networks"] = nets_info
    cert: dict[str, Any] = {
        "format": FORMAT_3,
        "model": None if model is None else model.name,
        "system": system,
        "workspace": {"lower": [exact_str(v) for v in workspace[0]], "upper": [exact_str(v) for v in workspace[1]]},
        "A": [[int(x) for x in row] for row in A],
        "B": [[int(x) for x in row] for row in B],
        "K": matrix_str(gain.K_rows),
        "P": matrix_str(gain.P_exact),
        "kappa": exact_str(gain.kappa_exact),
        "level": level,
        "level_upper": level_upper,
        "status": status,
        "constraints": constraints,
        "summary": info,
    }
    return attach_outcome(cert, info, counterexample, reason)


def _drop_witness(cert: dict[str, Any], exc: Exception) -> None:
    logger.warning("dropping a witness the kernel rejects: %s", exc)
    msg = str(exc)
    if "level_upper" in msg:
        cert["level_upper"] = None
    for j, c in enumerate(cert["constraints"]):
        if "epsilon_lower" in msg and (f"constraints[{j}]" in msg or len(cert["constraints"]) == 1):
            c["epsilon_lower"] = None


def certify_multi(
    model: FlatModel,
    gain: Gain,
    *,
    network_paths: Sequence[str] | None = None,
    networks: Sequence[ReluNetwork] | None = None,
    network_sources: Sequence[str] | None = None,
    epsilon_target_ratio: float = EPSILON_TARGET_RATIO,
    epsilon_rule: Literal["first", "second"] = "second",
    time_limit: float | None = None,
    progress: Callable[[str, float], None] | None = None,
    timings: dict[str, float] | None = None,
    lines: list[str] | None = None,
    engine: Engine | None = None,
    on_line: Callable[[str], None] | None = None,
    allow_model_mismatch: bool = False,
    mismatch_hint: str = MISMATCH_HINT_CLI,
) -> CertifyOutcome:
    """:func:`verify.certify.pipeline.certify_model` for a model with m > 1 inputs (the module
    docstring).

    Parameters
    ----------
    model : FlatModel
        The whole model (validated).
    gain : Gain
        The gain (K m x n), validated for the model's (A, B).
    network_paths : sequence of str, optional
        One network file per input (default: the configured files); ignored when ``networks`` is given.
    networks : sequence of ReluNetwork, optional
        One network per input, in memory (:func:`verify.certify.pipeline.certify_objects`).
    network_sources : sequence of str, optional
        Where each of ``networks`` came from (files), for messages and lines; default: in memory.
    epsilon_target_ratio, epsilon_rule, time_limit, progress, engine
        As for :func:`verify.certify.pipeline.certify_objects`.
    timings : dict, optional
        Seconds per stage measured before (``load``); the stages' are added to it.
    lines : list of str, optional
        Lines of the run so far; this run's lines are appended to it (default: a new list).
    on_line : callable(str) -> None, optional
        Called with each stage line as it is appended (when ``lines`` is not given).
    allow_model_mismatch : bool
        Use networks whose metadata ``model`` names another model (a warning and a line each).
    mismatch_hint : str
        How a refused mismatch says it can be overridden.

    Returns
    -------
    CertifyOutcome
        Never raises on a failed proof (the status says so).

    Raises
    ------
    verify.errors.VerifyError
        Bad input (one line naming the file or argument and the field).
    """

    from verify.epsilon import certify_epsilon
    from verify.level import LevelProblem, level_miqp, level_qp
    from verify.level.proof import ProofError, build_inclusion_tree

    timings = {} if timings is None else timings
    lines = stage_lines(lines, on_line)
    t0 = time.perf_counter()
    if networks is None:
        loaded = load_networks(model, network_paths)
        runs = [_Input(view=v, net=n, path=p) for v, n, p in loaded]
        labels = [str(p) for _, _, p in loaded]
    else:
        views = model.views()
        if len(networks) != len(views):
            raise InputError(f"networks: expected {len(views)} (one per input: {', '.join(i.name for i in model.inputs)}), "
                             f"found {len(networks)}")
        if network_sources is not None and len(network_sources) != len(networks):
            raise InputError(f"network_sources: expected {len(networks)} (one per network), found {len(network_sources)}")
        labels = list(network_sources) if network_sources is not None else [f"networks[{j}]" for j in range(len(views))]
        for net, label in zip(networks, labels):
            check_network_inputs(model, net, label)
        runs = [_Input(view=v, net=n, path=None if network_sources is None else Path(lab))
                for v, n, lab in zip(views, networks, labels)]
    warnings = [check_trained_for(r.net, model, label, allow=allow_model_mismatch, hint=mismatch_hint)
                for r, label in zip(runs, labels)]
    timings["load"] = timings.get("load", 0.0) + time.perf_counter() - t0
    lines.append(f"model {model.name}" + (f" (config {model.config})" if model.config else "") +
                 f", {model.m} inputs, gain {gain.name} ({gain.kind}), networks " +
                 ", ".join(f"{r.view.input_name}: {r.net.n_inputs}-{'-'.join(map(str, r.net.hidden_sizes))}-1 "
                           + (f"from {r.path.name}" if r.path is not None else "(in memory)")
                           for r in runs))
    for w in warnings:
        if w is not None:
            lines.append(w)
    lo_f, hi_f = model.workspace
    summary: dict[str, Any] = {"inputs": []}
    status, reason = Verdict.VERIFIED, None

    # -- per input: epsilon, then the level by two methods ---------------------------------------------
    for j, r in enumerate(runs):
        name = r.view.input_name
        t = time.perf_counter()
        eps_kwargs: dict[str, Any] = {} if time_limit is None else {"time_limit": max(time_limit / (2 * len(runs)), 1e-3)}
        r.eps = certify_epsilon(r.view, r.net, target_ratio=epsilon_target_ratio, rule=epsilon_rule, **eps_kwargs, engine=engine,
                                progress=None if progress is None else epsilon_progress(
                                    progress, f"epsilon ({name})", epsilon_target_ratio))
        timings[f"epsilon[{name}]"] = time.perf_counter() - t
        e = r.eps
        lines.append(f"{name}: epsilon certified <= {e.epsilon} (witness {e.lower:.6g}, ratio {e.ratio:.4f}, "
                     f"{e.leaves} boxes, {e.status})")
        eps_f = float(Fraction(e.epsilon))
        u_ratio = r.view.u_bar / r.view.u_scale
        if eps_f >= u_ratio:
            raise InputError(f"epsilon ({name}): certified bound {e.epsilon} >= u_bar/u_scale = {u_ratio}: nothing to certify")
        r.problem = LevelProblem(network=r.net, lower=lo_f, upper=hi_f, A=model.A, B=model.B, K=gain.K, P=gain.P,
                                 kappa=gain.kappa, epsilon=eps_f, u_bar=r.view.u_bar, u_scale=r.view.u_scale,
                                 model=model.name)
        try:
            t = time.perf_counter()
            r.lq = level_qp(r.problem)
            timings[f"level_qp[{name}]"] = time.perf_counter() - t
            t = time.perf_counter()
            r.lm = level_miqp(r.problem, time_limit=None if time_limit is None else max(time_limit / (4 * len(runs)), 1e-3))
            timings[f"level_miqp[{name}]"] = time.perf_counter() - t
        except SolverError as exc:
            status, reason = Verdict.INCONCLUSIVE, f"level of input {name} not computed: {exc}"
            lines.append(f"status inconclusive ({reason})")
            break
        rel = abs(r.lq.level - r.lm.level) / max(r.lq.level, r.lm.level, 1e-300)
        act = r.lq.active
        where = (f"network bound (sign {act['sign']:+d})" if act.get("kind") == "network"
                 else f"workspace face {act.get('input')} = {act.get('value')}")
        lines.append(f"{name}: level {r.lq.level:.10g} (qp) / {r.lm.level:.10g} (miqp), relative difference "
                     f"{rel:.1e}; active piece: {where}")
        summary["inputs"].append({
            "input": name,
            "level_qp": r.lq.level,
            "level_miqp": r.lm.level,
            "methods_relative_difference": rel,
            "active_piece": dict(act),
            "regions": r.lq.stats.get("regions"),
            "epsilon_certificate": {k: v for k, v in e.to_dict().items() if k not in ("tree", "seconds")},
            "tightened_bound": r.problem.bound,
        })
        if rel > LEVEL_AGREEMENT_RTOL and status == Verdict.VERIFIED:
            status, reason = Verdict.INCONCLUSIVE, f"the two level methods disagree for input {name} (relative difference {rel:.2e})"
        if e.status != "target_met":
            lines.append(f"note: epsilon refinement of {name} stopped at ratio {e.ratio:.4f} ({e.status}); the bound is valid but looser")
    summary["gain_notes"] = list(gain.notes)

    def constraint_records(proofs: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
        return [{"name": r.view.input_name, "network": r.net, "u_bar": r.view.u_bar_exact, "u_scale": r.view.u_scale_exact,
                 "epsilon": r.eps.epsilon if r.eps is not None else "0",
                 "epsilon_lower": r.eps.epsilon_lower() if r.eps is not None and pr else None, "proof": pr}
                for r, pr in zip(runs, proofs)]

    if any(r.lq is None or r.lm is None for r in runs):
        cert = assemble_multi(model=model, gain=gain, inputs=constraint_records([{} for _ in runs]),
                              workspace=model.workspace_exact, level="0", level_upper=None, status=Verdict.INCONCLUSIVE.value,
                              summary=summary, reason=reason, relative_degrees=model.relative_degrees)
        return CertifyOutcome(certificate=cert, status=Verdict.INCONCLUSIVE, lines=tuple(lines), timings=timings)

    levels = [min(r.lq.level, r.lm.level) for r in runs]
    jmin = int(np.argmin(levels))
    level_val = levels[jmin]
    summary["binding_input"] = runs[jmin].view.input_name
    lines.append(f"level {level_val:.10g}: the least of the inputs' levels (binding input {runs[jmin].view.input_name})")

    # -- one inclusion proof per input at the common level ---------------------------------------------
    t = time.perf_counter()
    proofs: list[dict[str, Any]] = [{"epsilon_tree": list(r.eps.tree)} for r in runs]
    level_str = round_decimal(level_val * (1 - LEVEL_BACKOFF), 12, up=False)
    proved = False
    for backoff in BACKOFFS:
        level_str = round_decimal(level_val * (1 - backoff), 12, up=False)
        trees = []
        try:
            for r in runs:
                trees.append(build_inclusion_tree(r.problem, float(Fraction(level_str)), engine=engine))
        except ProofError as exc:
            reason = str(exc)
            continue
        except SolverError as exc:
            status, reason = Verdict.INCONCLUSIVE, str(exc)
            break
        for pr, tree in zip(proofs, trees):
            pr["inclusion_tree"] = tree.nodes
        for s, tree in zip(summary["inputs"], trees):
            s["inclusion_tree"] = {"leaves": tree.leaves, "full_leaves": tree.full_leaves}
        summary["level_backoff"] = backoff
        proved = True
        if status == Verdict.VERIFIED:
            reason = None
        break
    if not proved:
        status = Verdict.INCONCLUSIVE
    timings["inclusion_proof"] = time.perf_counter() - t

    # -- second pass per input ---------------------------------------------------------------------------
    counterexample = None
    for j, (r, s) in enumerate(zip(runs, summary["inputs"])):
        name = r.view.input_name
        search, _ = second_pass(r.problem, r.view, r.net, r.eps.epsilon_float, level_str,
                                time_limit=None if time_limit is None else time_limit / (4 * len(runs)),
                                progress=progress, timings=timings, lines=lines, into=s, name=name)
        if search.status == "refuted" and search.point is not None and counterexample is None:
            status, reason = Verdict.REFUTED, f"the second pass found a point of E(P, level) violating {search.violation} ({name})"
            counterexample = {"kind": "inclusion", "input": j, "point": point_str(np.asarray(search.point)),
                              "violation": search.violation}

    # -- witnesses, the certificate, the kernel -----------------------------------------------------------
    zs = runs[jmin].lq.witness * (1 + UPPER_SCALE)
    level_upper = level_upper_witness(zs, gain.P)
    if status == Verdict.INCONCLUSIVE and reason is None:
        reason = "unknown"
    cert = assemble_multi(model=model, gain=gain, inputs=constraint_records(proofs), workspace=model.workspace_exact,
                          level=level_str, level_upper=level_upper, status=status.value, summary=summary,
                          counterexample=counterexample, reason=reason, relative_degrees=model.relative_degrees)
    t = time.perf_counter()
    status, reason = kernel_decides(cert, status, reason, _drop_witness, kernel_jobs(engine),
                                    progress=None if progress is None else kernel_progress(progress))
    timings["kernel_check"] = time.perf_counter() - t
    lines.append(f"level certified: {level_str}; status {status.value}" + (f" ({reason})" if reason else ""))
    return CertifyOutcome(certificate=cert, status=status, lines=tuple(lines), timings=timings)
