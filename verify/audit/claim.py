r"""Deciding a claimed error bound :math:`\sup_{Z_w} |\phi_u/u_{scale} - N| \le \epsilon_c`.

The claim holds when a certified box tree proves a bound at most the claim, re-checked by the
trusted kernel's epsilon link (:func:`kernel_check_epsilon`); it is false when a point of
:math:`Z_w` has an error above it, re-evaluated rigorously (``arb`` for phi_u, exact rationals for
the network): the witness first, then a refined tree, then the MILP counterexample search
(:func:`verify.epsilon.search_error_counterexample`); otherwise it is undecided.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING, Any

import numpy as np

from verify.certify.boxtree import decode_box_tree
from verify.epsilon.claim import error_bound_claim
from verify.errors import InputError, Verdict
from verify.numeric.defaults import ERROR_SEARCH_MAX_BOXES
from verify.numeric.exact import exact_number, exact_str
from verify.numeric.rounding import float_down
from verify.parallel import Engine

if TYPE_CHECKING:  # pragma: no cover
    from verify.epsilon import EpsilonResult
    from verify.model import FlatModel
    from verify.network import ReluNetwork

#: Default time budget (seconds) for deciding a claimed epsilon (refinement + MILP search).
CLAIM_TIME_LIMIT = 120.0
#: Leaf budget of the refined box tree when a claim lies between the witness and the bound.
CLAIM_MAX_LEAVES = 200_000
# ERROR_SEARCH_MAX_BOXES (imported above, re-exported): the box budget of the MILP counterexample
# search on a claim, :func:`verify.epsilon.search_error_counterexample`'s default. Defined once, in
# :mod:`verify.numeric.defaults`.

__all__ = ["CLAIM_MAX_LEAVES", "CLAIM_TIME_LIMIT", "ERROR_SEARCH_MAX_BOXES", "ClaimOutcome", "decide_claim", "error_bound_claim", "kernel_check_epsilon", "parse_claim"]


def kernel_check_epsilon(model: FlatModel, net: ReluNetwork, epsilon: str, tree: Sequence[int],
                         progress: Callable[[int, int], None] | None = None) -> int:
    """Re-check ``sup_{Z_w} |phi_u/u_scale - N| <= epsilon`` with the trusted kernel
    (:func:`verify.check.check_error_bound`: exact rationals and ``arb``) on the box tree ``tree``
    over the model's workspace. The kernel reads the claim from its JSON text, exactly.

    Parameters
    ----------
    model, net
        The model and the network.
    epsilon
        The bound, an exact decimal string.
    tree
        The pre-order box tree over the workspace.
    progress
        Called as ``progress(leaves checked, leaves)`` by the kernel
        (:func:`verify.check.check_error_bound`); the verdict does not depend on it.

    Returns
    -------
    int
        The number of leaves the kernel checked.

    Raises
    ------
    verify.check.CheckFailure
        If a leaf fails (or the claim is malformed).
    """
    from verify.check import check_error_bound, load_exact

    doc = load_exact(json.dumps(error_bound_claim(model, net, epsilon, tree)), "error-bound claim")
    return check_error_bound(doc) if progress is None else check_error_bound(doc, progress=progress)


@dataclass(frozen=True)
class ClaimOutcome:
    """The decision on a claimed epsilon.

    Attributes
    ----------
    verdict
        VERIFIED (the claim holds), REFUTED (a re-evaluated counterexample) or INCONCLUSIVE.
    claimed
        The claim as an exact string.
    counterexample
        ``{"point", "error", "error_float", "target", "network"}``: the point in network-input
        order inside the workspace, ``error`` a rigorous lower bound of the error there (rounded
        down to a double) and ``error_float`` the plain floating-point re-evaluation.
    proof
        How the claim was proven: ``{"kind": "box_tree", ...}``, re-checked by the kernel (a claim
        that only the floating-point MILP search supports is reported as inconclusive).
    reason
        One line.
    refined
        The refined epsilon result, when one was computed.
    """

    verdict: Verdict
    claimed: str
    counterexample: Mapping[str, Any] | None
    proof: Mapping[str, Any] | None
    reason: str
    refined: EpsilonResult | None = None
    seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """The decision as a JSON-serialisable dict of plain lists, numbers and strings (the ``--json`` form)."""
        return {
            "verdict": self.verdict.value,
            "claimed": self.claimed,
            "counterexample": None if self.counterexample is None else dict(self.counterexample),
            "proof": None if self.proof is None else dict(self.proof),
            "reason": self.reason,
            "seconds": self.seconds,
        }


def _counterexample(model: FlatModel, net: ReluNetwork, point: Sequence[float], claimed: Fraction) -> dict[str, Any] | None:
    """Re-evaluate a candidate point: a counterexample dict if its rigorous error exceeds the claim."""
    from verify.epsilon import point_error

    err, xq = point_error(model, net, list(point))
    if err <= claimed:
        return None
    x = np.array([float(v) for v in xq])
    target = float(model.target(x[None, :])[0])
    out = float(net.forward(x))
    return {"point": x.tolist(), "error": float_down(err), "error_float": abs(target - out),
            "target": target, "network": out, "inputs": list(net.inputs)}


def _tree_proof(model: FlatModel, net: ReluNetwork, eps: EpsilonResult, *, kernel: bool,
                progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    lo, hi = model.workspace
    tree = decode_box_tree(list(eps.tree), lo, hi)
    proof: dict[str, Any] = {
        "kind": "box_tree",
        "epsilon": eps.epsilon,
        "inputs": list(eps.inputs),
        "box": {"lower": list(eps.box_lower), "upper": list(eps.box_upper)},
        "leaves": eps.leaves,
        "max_depth": tree.max_depth,
        "splits_per_input": dict(zip(eps.inputs, (int(s) for s in tree.splits))),
        "epsilon_tree": list(eps.tree),
        "kernel_checked": False,
    }
    if kernel:
        t = time.perf_counter()
        leaves = kernel_check_epsilon(model, net, eps.epsilon, eps.tree, progress=progress)
        proof["kernel_checked"] = True
        proof["kernel_seconds"] = time.perf_counter() - t
        proof["kernel_leaves"] = leaves
    return proof


def decide_claim(model: FlatModel, net: ReluNetwork, eps: EpsilonResult, claimed: str | float | Fraction, *,
                 time_limit: float = CLAIM_TIME_LIMIT, kernel: bool = True, engine: Engine | None = None,
                 progress: Callable[[str, float], None] | None = None) -> ClaimOutcome:
    """Decide ``sup_{Z_w} |phi_u/u_scale - N| <= claimed`` from a certified ``eps``.

    The attempts, in order (:mod:`verify.audit.claim`): the certified bound, the witness, a refined
    box tree, the MILP counterexample search.

    Parameters
    ----------
    model, net
        The model (its workspace and phi_u) and the network.
    eps
        The certified epsilon of ``net`` over the workspace, with its box tree and witness.
    claimed
        The claimed bound (see :func:`parse_claim`).
    time_limit
        Seconds for the refinement and the search together.
    kernel
        Re-check a box-tree proof with the trusted kernel.
    engine
        Where a refinement's boxes are evaluated (:mod:`verify.parallel`; default in process).
    progress
        Called as ``progress(stage, fraction)``, never decreasing within a stage, for the stages
        that run: ``"claim: refined epsilon"`` (:class:`verify.epsilon.search.RatioProgress`
        towards the claim's ratio), ``"claim: kernel check"`` (leaves checked / leaves) and
        ``"claim: error search"`` (boxes examined / :data:`ERROR_SEARCH_MAX_BOXES`, the search's
        budget; it may end sooner). It changes nothing decided.

    Returns
    -------
    ClaimOutcome
        VERIFIED with a kernel-checked proof, REFUTED with a re-evaluated counterexample, or
        INCONCLUSIVE with the reason.
    """
    from verify.check import CheckFailure
    from verify.epsilon import certify_epsilon, search_error_counterexample
    from verify.epsilon.search import RatioProgress

    t0 = time.perf_counter()
    c = parse_claim(claimed)
    c_str = exact_str(c)
    E = Fraction(eps.epsilon)

    def done(verdict: Verdict, reason: str, cx: Mapping[str, Any] | None = None, proof: Mapping[str, Any] | None = None,
             refined: EpsilonResult | None = None) -> ClaimOutcome:
        return ClaimOutcome(verdict, c_str, cx, proof, reason, refined, time.perf_counter() - t0)

    def stage(name: str) -> Callable[[float], None] | None:
        return None if progress is None else (lambda f: progress(f"claim: {name}", f))

    def proven(e: EpsilonResult, how: str) -> ClaimOutcome:
        report = stage("kernel check")
        try:
            proof = _tree_proof(model, net, e, kernel=kernel,
                                progress=None if report is None else (lambda done, total: report(done / total if total else 1.0)))
        except CheckFailure as exc:  # pragma: no cover - the producer and the kernel disagree
            return done(Verdict.INCONCLUSIVE, f"the kernel rejects the box tree of epsilon {e.epsilon}: {exc}")
        return done(Verdict.VERIFIED, f"{how}: the box tree ({e.leaves} boxes) proves epsilon <= {e.epsilon} <= {c_str}",
                    proof=proof, refined=None if e is eps else e)

    if c >= E:
        return proven(eps, "certified bound")
    if Fraction(eps.lower) > c:
        cx = _counterexample(model, net, eps.witness, c)
        if cx is not None:
            return done(Verdict.REFUTED, f"the witness has error {cx['error']:.9g} > {c_str}", cx)
    deadline = t0 + time_limit
    refined = None
    ratio = float(c) / eps.lower if eps.lower > 0 else math.inf
    if ratio > 1 + 1e-7:
        budget = max(1e-3, 0.5 * (deadline - time.perf_counter()))
        target = min(ratio, 1e6)
        report_eps = stage("refined epsilon")
        measure = RatioProgress(target)
        refined = certify_epsilon(model, net, target_ratio=target, max_leaves=CLAIM_MAX_LEAVES,
                                  time_limit=budget, engine=engine,
                                  progress=None if report_eps is None else (lambda n, up, low: report_eps(measure(n, up, low))))
        if Fraction(refined.epsilon) <= c:
            return proven(refined, "refined bound")
        if Fraction(refined.lower) > c:
            cx = _counterexample(model, net, refined.witness, c)
            if cx is not None:
                return done(Verdict.REFUTED, f"a refined witness has error {cx['error']:.9g} > {c_str}", cx,
                            refined=refined)
    best = eps if refined is None or Fraction(eps.epsilon) <= Fraction(refined.epsilon) else refined
    lower = max(eps.lower, refined.lower) if refined is not None else eps.lower
    remaining = deadline - time.perf_counter()
    if remaining <= 0:
        return done(Verdict.INCONCLUSIVE, f"time limit reached between the witness error {lower:.9g} and the certified "
                    f"bound {best.epsilon}", refined=refined)
    report_search = stage("error search")
    search = search_error_counterexample(model, net, c_str, time_limit=remaining, max_boxes=ERROR_SEARCH_MAX_BOXES,
                                         progress=None if report_search is None else (
                                             lambda boxes, top, best: report_search(boxes / ERROR_SEARCH_MAX_BOXES)))
    if search.status == "refuted" and search.point is not None:
        cx = _counterexample(model, net, search.point, c)
        if cx is not None:
            return done(Verdict.REFUTED, f"MILP search: error {cx['error']:.9g} > {c_str}", cx, refined=refined)
    if search.status == "verified":
        # the MILP search rests on floating-point solver bounds: a second opinion, not a proof, so
        # the claim stays undecided until a kernel-checkable box tree closes it
        return done(Verdict.INCONCLUSIVE, f"no counterexample: the MILP search bounds the error by {search.upper} "
                    f"<= {c_str} in floating point, but no kernel-checked box tree reached the claim within the budget",
                    refined=refined)
    return done(Verdict.INCONCLUSIVE, f"undecided: witness error {lower:.9g} <= claim {c_str} < certified bound "
                f"{best.epsilon}; MILP search: {search.reason or search.status}", refined=refined)


def parse_claim(claimed: object) -> Fraction:
    """Read a claimed epsilon (``--claimed-epsilon``) as an exact number.

    Parameters
    ----------
    claimed
        A decimal or ``"p/q"`` string, an int, a Fraction, or a finite float (read as the decimal
        it spells).

    Returns
    -------
    Fraction
        The claim, exactly.

    Raises
    ------
    InputError
        If it is not a finite number >= 0.
    """
    where = "--claimed-epsilon"
    value = claimed if isinstance(claimed, (str, int, float, Fraction)) else str(claimed)
    try:
        c = exact_number(value, where, floats=True)
    except InputError:
        raise InputError(f"{where}: expected a finite number >= 0, found {claimed!r}") from None
    if c < 0:
        raise InputError(f"{where}: expected a finite number >= 0, found {claimed!r}")
    return c
