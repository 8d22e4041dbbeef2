"""The audit of a network file against a model, :func:`audit_network` (``verify audit``): it loads
and checks the network (:mod:`.loading`), computes the facts over the workspace (:mod:`.facts`),
the exact output range, the certified epsilon, decides a claim (:mod:`.claim`) and, for a gain,
the certified level (:mod:`.level`)."""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path

import numpy as np

from verify.audit.claim import CLAIM_TIME_LIMIT, decide_claim, parse_claim
from verify.audit.facts import network_facts
from verify.audit.level import level_for_gain
from verify.audit.loading import load_audited_network
from verify.audit.result import AuditResult
from verify.errors import InputError
from verify.numeric.defaults import AUDIT_EPSILON_SECONDS, EPSILON_TARGET_RATIO
from verify.numeric.exact import exact_str
from verify.parallel import Engine

logger = logging.getLogger(__name__)

#: Relative disagreement allowed between the MILP output range and the vertex maximum over the
#: regions before the audit warns (both are exact up to floating point). A warning never changes
#: a verdict.
RANGE_AGREEMENT_RTOL = 1e-7
# EPSILON_TARGET_RATIO (imported above, re-exported): the target ratio of the audit's epsilon
# refinement, :func:`verify.epsilon.certify_epsilon`'s default, so that the progress measure stops
# where the refinement does. Defined once, in :mod:`verify.numeric.defaults`.

__all__ = ["EPSILON_TARGET_RATIO", "RANGE_AGREEMENT_RTOL", "audit_network"]


def audit_network(network_path: str | Path, model_arg: str | Path, *, config: str | None = None,
                  claimed_epsilon: str | float | Fraction | None = None, gain: str | None = None,
                  time_limit: float = CLAIM_TIME_LIMIT, kernel: bool = True, allow_pickle: bool = False,
                  engine: Engine | None = None, progress: Callable[[str, float], None] | None = None,
                  allow_model_mismatch: bool = False) -> AuditResult:
    """Audit a network file against a model (see :mod:`verify.audit`).

    Parameters
    ----------
    network_path
        JSON, ONNX (``.onnx``) or torch (``.pt``/``.pth``) network file.
    model_arg
        A shipped model name or a model folder.
    config
        The model's named configuration (its workspace is used).
    claimed_epsilon
        A claimed error bound to decide (exact number or decimal string), or None.
    gain
        A gain preset of the model: adds the certified level and its tightness ratio.
    time_limit
        Seconds for deciding the claim.
    kernel
        Re-check a box-tree proof of the claim with the trusted kernel.
    allow_pickle
        Admit a torch file holding a pickled module (loading it runs code from the file).
    engine
        Where the error-bound boxes are evaluated (:mod:`verify.parallel`; default in process);
        the result is the same on any engine.
    progress
        Called as ``progress(stage, fraction)`` (the shape of
        :func:`verify.certify.pipeline.certify_model`'s), the fraction never decreasing within a
        stage. The stages, in order: ``"regions"`` (cells subdivided, :func:`network_facts`),
        ``"output range"`` (0, then 1 once both MILPs are solved), ``"epsilon"`` (the refinement,
        :class:`verify.epsilon.search.RatioProgress`), with ``claimed_epsilon`` those of
        :func:`decide_claim` (``"claim: refined epsilon"``, ``"claim: kernel check"``, ``"claim:
        error search"``), with ``gain`` ``"level: STAGE"`` for each stage of the pipeline and
        ``"level: ray cast"``. It changes nothing computed.
    allow_model_mismatch
        Audit a network whose metadata ``model`` names another model (default: refused with one
        line, exit 2, before any work; a network without the field is accepted).

    Raises
    ------
    InputError, IllPosedError
        Bad files, inputs inconsistent with the model, phi_u undefined on the workspace, a bad claim.
    """
    from verify.epsilon import certify_epsilon
    from verify.epsilon.search import RatioProgress
    from verify.encoding.extremes import output_range
    from verify.model import load_model

    if not (isinstance(time_limit, (int, float)) and math.isfinite(time_limit) and time_limit > 0):
        raise InputError(f"--time-limit: expected a positive number of seconds, found {time_limit!r}")
    if claimed_epsilon is not None:
        parse_claim(claimed_epsilon)  # bad input fails before any work
    timings: dict[str, float] = {}
    warnings: list[str] = []
    t = time.perf_counter()
    model = load_model(model_arg, config=config)
    if model.m > 1:
        raise InputError(f"--model: verify audit takes a single-input model; {model.name} has {model.m} inputs "
                         f"(certify its networks together with verify certify {model.name})")
    net, fmt, names_from = load_audited_network(network_path, model, allow_pickle=allow_pickle)
    from verify.certify.outcome import check_trained_for

    # a network recording another model is refused before any work (as by verify certify)
    mismatch = check_trained_for(net, model, str(network_path), allow=allow_model_mismatch)
    if mismatch is not None:
        warnings.append(mismatch)
    timings["load"] = time.perf_counter() - t
    lo, hi = model.workspace
    box = net.input_box
    if box is not None and (np.any(box[0] > lo) or np.any(box[1] < hi)):
        warnings.append(f"the network's own input box [{box[0].tolist()}, {box[1].tolist()}] does not contain the "
                        f"model's workspace: it was trained on a smaller box")
    t = time.perf_counter()
    facts = network_facts(net, lo, hi, progress=None if progress is None else (lambda f: progress("regions", f)))
    timings["regions"] = time.perf_counter() - t
    t = time.perf_counter()
    if progress is not None:
        progress("output range", 0.0)
    rng = output_range(net, lo, hi)
    if progress is not None:
        progress("output range", 1.0)
    timings["output_range"] = time.perf_counter() - t
    if rng.status != "optimal":
        warnings.append(f"output range: MILP status {rng.status} (the bounds stay valid)")
    for mine, ref, what in ((rng.minimum.point_value, facts.vertex_min, "minimum"),
                            (rng.maximum.point_value, facts.vertex_max, "maximum")):
        if mine is not None and abs(mine - ref) > RANGE_AGREEMENT_RTOL * max(1.0, abs(ref)):
            warnings.append(f"output range: the MILP {what} {mine:.12g} and the vertex {what} {ref:.12g} disagree")
    t = time.perf_counter()
    measure = RatioProgress(EPSILON_TARGET_RATIO)
    eps = certify_epsilon(model, net, target_ratio=EPSILON_TARGET_RATIO, time_limit=AUDIT_EPSILON_SECONDS, engine=engine,
                          progress=None if progress is None else (lambda n, up, low: progress("epsilon", measure(n, up, low))))
    timings["epsilon"] = time.perf_counter() - t
    claim = None
    if claimed_epsilon is not None:
        t = time.perf_counter()
        claim = decide_claim(model, net, eps, claimed_epsilon, time_limit=time_limit, kernel=kernel, engine=engine,
                             progress=progress)
        timings["claim"] = time.perf_counter() - t
    level = None
    if gain is not None:
        t = time.perf_counter()
        level, _ = level_for_gain(model_arg, config, gain, Path(network_path), model, progress=progress,
                                  allow_model_mismatch=allow_model_mismatch)
        timings["level"] = time.perf_counter() - t
    lo_e, hi_e = model.workspace_exact
    return AuditResult(
        network_path=str(network_path), format=fmt, names_from=names_from, model=model.name, config=model.config,
        inputs=net.inputs, layer_sizes=net.layer_sizes,
        workspace=(tuple(exact_str(v) for v in lo_e), tuple(exact_str(v) for v in hi_e)),
        facts=facts, output_range=rng, epsilon=eps, claim=claim, level=level, warnings=tuple(warnings),
        timings=timings, model_obj=model, network_obj=net,
    )
