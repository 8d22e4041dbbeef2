r"""The counterexample search: a second pass on the error bound, by MILP, independent of the box tree.

On each box :math:`B` of a partition, the affine function :math:`\ell(x) = c_0 + a^\top (x - m)`
(:math:`a \approx \nabla t(m)`, :math:`c_0 \approx t(m)`) satisfies
:math:`-\rho_- \le t - \ell \le \rho_+` on :math:`B` with the rigorous (Taylor, interval Hessian
:math:`H(B)`, :math:`h = x - m`, :math:`|h_i| \le r_i`; :class:`AffineEstimator`)

.. math::
    \rho_\pm = |t(m) - c_0| + \sum_i |\partial_i t(m) - a_i|\, r_i
        + \tfrac12 \Big( \sum_i \max(0, \pm H_{ii}(B))\, r_i^2 + \sum_{i \ne j} |H_{ij}(B)|\, r_i r_j \Big),

each capped by the first-order :math:`|t(m) - c_0| + \sum_i \sup_B |\partial_i t - a_i|\, r_i`;
so :math:`\ell - \rho_-` and :math:`\ell + \rho_+` are under- and over-estimators and

.. math::
    \sup_B (N - t) \le \max_{x \in B} \big(N(x) - a^\top x\big) + a^\top m - c_0 + \rho_-, \qquad
    \sup_B (t - N) \le \max_{x \in B} \big(a^\top x - N(x)\big) + c_0 - a^\top m + \rho_+ .

Each maximum is one MILP (big-M encoding, HiGHS, gaps 0) of a ReLU network: :math:`\pm N` with one
extra, always active, pass-through neuron carrying :math:`\mp a^\top x` (:func:`tilted_network`;
solved by :func:`verify.encoding.extremes.network_extreme`). An optimum point is a *candidate*: it
is re-evaluated (``forward_exact`` and ``arb``) and reported as ``'refuted'`` only if the
re-evaluated error exceeds the claim. When every box's bound is at most the claim, the claim holds
(``'verified'``, up to the MILP's floating-point tolerances, covered by the margins
:data:`~verify.numeric.tolerances.EPSILON_MILP_MARGIN_ABS` and
:data:`~verify.numeric.tolerances.EPSILON_MILP_MARGIN_REL`); boxes whose bound exceeds it are
bisected where the Hessian term is largest. Cheaper bounds come first on each box: a sampled
lower estimate of the right-hand side (above the claim: bisect at once), the interval and LP
bounds of the tilted network, and only then the MILP. A time limit or a non-optimal solve gives
``'inconclusive'``.

Pyomo and HiGHS are imported only when :func:`search_error_counterexample` runs.
"""

from __future__ import annotations

import dataclasses
import heapq
import itertools
import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING

import numpy as np

from verify.epsilon.enclosure import BoxEvaluator
from verify.epsilon.inputs import (
    check_defined,
    check_margin,
    check_pair,
    check_positive,
    resolve_box,
)
from verify.epsilon.numbers import ExactNumber, arb_exact, exact_value
from verify.epsilon.results import ErrorSearchResult, Progress, SearchStatus
from verify.epsilon.witness import Witness
from verify.errors import DomainError, InputError, SolverError
from verify.network.core import ReluNetwork
from verify.numeric.defaults import (
    ERROR_SEARCH_MAX_BOXES,  # re-exported: the one definition
)
from verify.numeric.exact import exact_str
from verify.numeric.rounding import float_down, float_up
from verify.numeric.tolerances import (
    EPSILON_CANDIDATE_SLACK,
    EPSILON_MILP_MARGIN_ABS,
    EPSILON_MILP_MARGIN_REL,
)

if TYPE_CHECKING:  # pragma: no cover
    from verify.model.model import FlatModel

logger = logging.getLogger(__name__)


__all__ = ["ERROR_SEARCH_MAX_BOXES", "AffineEstimator", "RatioProgress", "search_error_counterexample", "tilted_network"]


class RatioProgress:
    r"""A monotone fraction done of a refinement that drives ``upper / lower`` down to a target ratio.

    Made for the progress callbacks ``progress(count, upper, lower)`` of
    :func:`~verify.epsilon.certify.certify_epsilon` (which stops when ``epsilon / witness <=
    target_ratio``): with :math:`r = u/\ell` the ratio of a call and :math:`r_0` that of the first
    call with a finite ratio,

    .. math::
        f = \frac{\log(r_0 - 1) - \log(r - 1)}{\log(r_0 - 1) - \log(t - 1)}

    clipped to 0..1 and never below a fraction returned before; 1 once :math:`r \le t`. The
    excess :math:`r - 1` shrinks about geometrically with the rounds of bisection, so ``f`` grows
    about evenly with them, where the quotient ``(t - 1) / (r - 1)`` stays near 0 until the last
    round (shipped Quad1D, its nine rounds: 0, 5, 12, 16, 19, 24, 35, 40, 100 % here, against
    0, 0, 0, 0.1, 0.1, 0.1, 0.3, 0.5, 100 % for the quotient; a round that closes many boxes at
    once still jumps). A call whose ``lower`` is not positive, or whose values
    are not finite, returns the previous fraction. For display only: it decides nothing.

    Parameters
    ----------
    target_ratio : float
        The ratio at which the refinement stops (> 1; a value <= 1 reads as ``1 + 1e-12``).

    Examples
    --------
    >>> f = RatioProgress(1.01)
    >>> f(1, 73.4, 1.0), round(f(30, 9.2, 1.0), 2), f(75, 1.009, 1.0)
    (0.0, 0.25, 1.0)
    """

    def __init__(self, target_ratio: float) -> None:
        self.log_target = math.log(max(float(target_ratio) - 1.0, 1e-12))
        self.log_start: float | None = None
        self.frac = 0.0

    def __call__(self, count: int, upper: float, lower: float) -> float:
        """The fraction done after a call ``progress(count, upper, lower)``.

        Parameters
        ----------
        count : int
            Leaves or boxes so far (not used: the fraction follows the ratio).
        upper : float
            The largest open bound.
        lower : float
            The best lower bound found (the witness's error).

        Returns
        -------
        float
            The fraction, in 0..1, never decreasing from call to call.
        """
        if not (math.isfinite(upper) and math.isfinite(lower) and lower > 0):
            return self.frac
        excess = upper / lower - 1.0
        if excess <= math.exp(self.log_target):
            self.frac = 1.0
            return self.frac
        here = math.log(excess)
        if self.log_start is None:
            self.log_start = here
        span = self.log_start - self.log_target
        if span > 0:
            self.frac = max(self.frac, min(1.0, max(0.0, (self.log_start - here) / span)))
        return self.frac


def tilted_network(net: ReluNetwork, a: np.ndarray, sign: float, lo: np.ndarray, hi: np.ndarray) -> ReluNetwork:
    """A ReLU network computing ``sign * (N(x) - a'x)`` on the box: ``sign * N`` plus one
    pass-through neuron per hidden layer carrying ``-sign a'x + beta`` (pre-activation >= 1 on the
    box, hence always active), and ``-beta`` in the output bias.

    Parameters
    ----------
    net
        The network N.
    a
        The tilt (one coefficient per input).
    sign
        +1.0 or -1.0.
    lo, hi
        The box (floats) on which the pass-through neuron must stay active.

    Returns
    -------
    ReluNetwork
        A network equal to ``sign * (N(x) - a'x)`` on ``[lo, hi]`` (up to rounding of ``beta``).
    """
    c = -sign * np.asarray(a, dtype=float)
    beta = -float(np.sum(np.minimum(c * lo, c * hi))) + 1.0  # -min_box(c'x) + 1
    Ws, bs = [np.asarray(w, dtype=float) for w in net.weights], [np.asarray(b, dtype=float) for b in net.biases]
    L = len(Ws)
    out_w, out_b = [], []
    for k in range(L - 1):
        W, b = Ws[k], bs[k]
        if k == 0:
            W2 = np.vstack([W, c[None, :]])
            b2 = np.concatenate([b, [beta]])
        else:
            W2 = np.zeros((W.shape[0] + 1, W.shape[1] + 1))
            W2[:-1, :-1] = W
            W2[-1, -1] = 1.0
            b2 = np.concatenate([b, [0.0]])
        out_w.append(W2)
        out_b.append(b2)
    Wl, bl = Ws[-1], bs[-1]
    if L == 1:  # an affine network: no hidden layer to carry the pass-through
        out_w.append(sign * Wl + c[None, :])
        out_b.append(sign * bl)
    else:
        out_w.append(np.hstack([sign * Wl, [[1.0]]]))
        out_b.append(sign * bl - beta)
    return ReluNetwork(net.inputs, tuple(out_w), tuple(out_b))


class AffineEstimator:
    r"""Affine estimators of the target on a box with rigorous one-sided remainders.

    With :math:`h = x - m`, Taylor's theorem gives
    :math:`t(x) = t(m) + \nabla t(m)^\top h + \tfrac12 h^\top H(\xi) h`, so with float
    :math:`c_0 \approx t(m)`, :math:`a \approx \nabla t(m)` and :math:`\ell = c_0 + a^\top h`,

    .. math::
        -\rho_- \le t - \ell \le \rho_+, \quad
        \rho_\pm = \delta + \tfrac12 \Big( \sum_i \max(0, \pm H_{ii}) r_i^2 + \sum_{i \ne j} |H_{ij}| r_i r_j \Big),

    :math:`\delta = |t(m) - c_0| + \sum_i |\partial_i t(m) - a_i| r_i`, with interval enclosures of
    the Hessian over the box (each :math:`\rho_\pm` is also capped by the first-order bound
    :math:`|t(m) - c_0| + \sum_i \sup_B |\partial_i t - a_i| r_i`).

    Parameters
    ----------
    model
        The model; the Hessian expressions of its target are built once here.
    """

    def __init__(self, model: FlatModel) -> None:
        from verify.model import diff

        self.model = model
        names = model.network_inputs
        self.d = len(names)
        g = model.target_gradient_exprs
        self.hess = {(i, j): diff(g[i], names[j]) for i in range(self.d) for j in range(i, self.d)}

    def at(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, float, np.ndarray, float, float, np.ndarray]:
        """(m, c0, a, rho_minus, rho_plus, split scores) for the box ``[lo, hi]`` (floats, exact).

        Raises
        ------
        DomainError
            When the target or its derivatives cannot be enclosed on the box.
        """
        from verify.model import eval_interval

        model, d = self.model, self.d
        m = (lo + hi) / 2
        c0 = float(model.target(m))
        a = np.asarray(model.target_gradient(m), dtype=float)
        mq = [Fraction(float(v)) for v in m]
        r = [max(Fraction(float(hi[i])) - mq[i], mq[i] - Fraction(float(lo[i]))) for i in range(d)]
        t = model.target_interval(mq, mq)
        c0q = Fraction(c0)
        dev0 = max(abs(arb_exact(t.lo) - c0q), abs(arb_exact(t.hi) - c0q))
        gpt = model.target_gradient_interval(mq, mq)
        gbox = model.target_gradient_interval([float(v) for v in lo], [float(v) for v in hi])
        dev1, first = dev0, dev0
        for i in range(d):
            ai = Fraction(float(a[i]))
            dev1 += max(abs(arb_exact(gpt[i].lo) - ai), abs(arb_exact(gpt[i].hi) - ai)) * r[i]
            first += max(abs(arb_exact(gbox[i].lo) - ai), abs(arb_exact(gbox[i].hi) - ai)) * r[i]
        box = model.input_box([float(v) for v in lo], [float(v) for v in hi])
        Hlo: dict[tuple[int, int], Fraction] = {}
        Hhi: dict[tuple[int, int], Fraction] = {}
        for (i, j), e in self.hess.items():
            I = eval_interval(e, box)
            Hlo[(i, j)], Hhi[(i, j)] = arb_exact(I.lo), arb_exact(I.hi)
        cross = Fraction(0)
        diag_minus, diag_plus = Fraction(0), Fraction(0)
        score = np.zeros(d)
        for (i, j) in self.hess:
            mag = max(abs(Hlo[(i, j)]), abs(Hhi[(i, j)]))
            if i == j:
                diag_minus += max(Fraction(0), -Hlo[(i, i)]) * r[i] * r[i]
                diag_plus += max(Fraction(0), Hhi[(i, i)]) * r[i] * r[i]
                score[i] += float(mag * r[i] * r[i])
            else:
                cross += 2 * mag * r[i] * r[j]
                score[i] += float(mag * r[i] * r[j])
                score[j] += float(mag * r[i] * r[j])
        rho_minus = min(dev1 + (diag_minus + cross) / 2, first)
        rho_plus = min(dev1 + (diag_plus + cross) / 2, first)
        return m, c0, a, float_up(rho_minus), float_up(rho_plus), score


@dataclass(order=True)
class _SearchBox:
    key: float
    seq: int
    lo: np.ndarray = dataclasses.field(compare=False)
    hi: np.ndarray = dataclasses.field(compare=False)


def search_error_counterexample(
    model: FlatModel,
    net: ReluNetwork,
    claimed: ExactNumber,
    *,
    lower: Sequence[ExactNumber] | None = None,
    upper: Sequence[ExactNumber] | None = None,
    time_limit: float = 60.0,
    max_boxes: int = ERROR_SEARCH_MAX_BOXES,
    max_nodes: int | None = None,
    presample: bool = True,
    seed: int = 0,
    progress: Progress | None = None,
    margin_abs: float = EPSILON_MILP_MARGIN_ABS,
    margin_rel: float = EPSILON_MILP_MARGIN_REL,
    candidate_slack: float = EPSILON_CANDIDATE_SLACK,
) -> ErrorSearchResult:
    r"""Find a point where ``|phi_u/u_scale - N| > claimed``, or prove that none exists.

    MILP over the big-M network encoding with affine under/over-estimators of the target on the
    boxes of a partition (see the module docstring). On each box and for each sign, in order of
    cost: a sampled lower estimate of the relaxation bound (above the claim: bisect without a
    solve), the interval and LP bounds of the tilted network, then the MILP (gaps 0). Every
    candidate point is re-evaluated exactly before a refutation is reported.

    Parameters
    ----------
    model, net
        The model and its network (inputs in the model's order).
    claimed
        The claimed epsilon (exact number: decimal string, Fraction, int or float).
    lower, upper
        The box (default: the workspace).
    time_limit
        Seconds in all. Running out gives ``'inconclusive'``.
    max_boxes
        Budget of boxes examined (default :data:`~verify.epsilon.search.ERROR_SEARCH_MAX_BOXES`).
    max_nodes
        Budget of MILP branch-and-bound nodes in all (HiGHS's node count; ``None``: none). Each
        MILP may use what is left (``mip_max_nodes``); the search stops, ``'inconclusive'``, once
        a MILP ends at that limit or nothing is left. With ``max_boxes`` it is a budget of work
        that does not depend on the machine's speed: a search that ends within both budgets and
        ``time_limit`` gives the same result on any machine, where one cut by the clock does not.
    presample
        First try sampled points with local ascent (cheap refutations).
    seed
        Seed of the sampling.
    progress
        Called as ``progress(boxes, top, best)`` after each box examined (not after a presampled
        refutation, which examines none): ``boxes`` the boxes examined so far (at most
        ``max_boxes``, the budget), ``top`` the largest bound of the boxes still open (the
        largest proven box bound once none is: the search verifies when it ends <= ``claimed``;
        ``inf`` while an open box has no finite bound) and ``best`` the largest rigorous error
        found so far (0 if none). The search stops at the first of: every box closed, a
        refutation, ``max_boxes`` boxes, ``max_nodes`` MILP nodes or ``time_limit`` seconds, so ``boxes / max_boxes`` is the
        fraction of the box budget used, an honest upper-bounded measure for a bar. Nothing it
        does changes the result.
    margin_abs, margin_rel
        Absolute and relative margins added to every box bound before it is compared with the
        claim (:data:`~verify.numeric.tolerances.EPSILON_MILP_MARGIN_ABS`,
        :data:`~verify.numeric.tolerances.EPSILON_MILP_MARGIN_REL`; larger is safer).
    candidate_slack
        Points whose float error is above ``claimed * (1 - candidate_slack)`` are re-evaluated
        rigorously (:data:`~verify.numeric.tolerances.EPSILON_CANDIDATE_SLACK`).

    Returns
    -------
    ErrorSearchResult
        ``'verified'`` only when every box was closed by a bound (interval, LP or an optimal MILP)
        at most the claim minus the margins ``margin_abs``, ``margin_rel``.

    Raises
    ------
    DomainError
        If phi_u is (or cannot be proven) defined on the whole box.
    DimensionError, InputError
        Inputs that do not match the model, a malformed box, claim or option.
    """
    from verify.bounds import interval_bounds, lp_tightened_bounds
    from verify.encoding.extremes import network_extreme

    t0 = time.perf_counter()
    check_pair(model, net)
    c_q = exact_value(claimed, "claimed")
    if c_q < 0:
        raise InputError(f"claimed: expected a number >= 0, found {claimed!r}")
    check_positive("time_limit", time_limit)
    check_positive("max_boxes", max_boxes, integer=True)
    if max_nodes is not None:
        check_positive("max_nodes", max_nodes, integer=True)
    check_margin("margin_abs", margin_abs)
    check_margin("margin_rel", margin_rel)
    check_margin("candidate_slack", candidate_slack)
    lo, hi = resolve_box(model, lower, upper)
    check_defined(model, lo, hi)
    claimed_str = exact_str(c_q)
    c_f = float(c_q)
    ev = BoxEvaluator(model, net)
    est = AffineEstimator(model)
    wit = Witness(model, net, ev, lo, hi)
    counts = {"milps": 0, "lps": 0, "nodes": 0}
    d = ev.d
    corners = (np.arange(2**d)[:, None] >> np.arange(d)[None, :] & 1).astype(float) if d <= 10 else np.zeros((0, d))

    def elapsed() -> float:
        return time.perf_counter() - t0

    def result(status: SearchStatus, upper_: float | None, boxes: int, reason: str) -> ErrorSearchResult:
        pt = wit.point if wit.value > 0 else None
        err = float_down(wit.value) if wit.value > 0 else None
        logger.info("error search (claim %s): %s, %s (%d MILPs, %d nodes, %d LP bounds)", claimed_str, status, reason,
                    counts["milps"], counts["nodes"], counts["lps"])
        return ErrorSearchResult(status, pt, err, claimed_str, upper_, boxes, counts["milps"], elapsed(), reason)

    def refuted() -> bool:
        return wit.value > c_q

    def margin(*terms: float) -> float:
        return margin_abs + margin_rel * sum(abs(t) for t in terms)

    if presample:
        rng = np.random.default_rng(seed)
        wit.initial(rng, samples=4096, starts=4)
        if refuted():
            return result("refuted", None, 0, f"sampled point with error {float(wit.value):.9g} > {claimed_str}")

    # outward float box (contains the exact box)
    blo = np.array([float_down(x) for x in lo])
    bhi = np.array([float_up(x) for x in hi])
    heap: list[_SearchBox] = [_SearchBox(-math.inf, 0, blo, bhi)]
    seq = itertools.count(1)
    proven_upper = -math.inf
    boxes = 0
    unresolved = 0
    timed_out = 0
    while heap:
        if elapsed() > time_limit:
            return result("inconclusive", None, boxes, f"time limit {time_limit:g}s reached with {len(heap)} open boxes")
        if boxes >= max_boxes:
            return result("inconclusive", None, boxes, f"box budget {max_boxes} reached with {len(heap)} open boxes")
        item = heapq.heappop(heap)
        blo_, bhi_ = item.lo, item.hi
        boxes += 1
        try:
            m, c0, a, rho_m, rho_p, score = est.at(blo_, bhi_)
        except DomainError as exc:
            raise DomainError(f"{model.source}: phi_u undefined near ({', '.join(f'{v:.9g}' for v in (blo_ + bhi_) / 2)}): {exc}") from None
        am = float(a @ m)
        # sampled points of the box: candidates, and a lower estimate of each side's bound
        P = np.vstack([m[None, :], blo_ + corners * (bhi_ - blo_)])
        NP = net.forward(P)
        tP = ev.target_np(P)
        errP = np.nan_to_num(np.abs(tP - NP), nan=-1.0)
        if errP.max() > c_f * (1 - candidate_slack):
            for k in np.argsort(-errP)[:3]:
                wit.offer(P[k])
            if refuted():
                return result("refuted", None, boxes, f"a point of a box re-evaluates to error {float(wit.value):.9g} > {claimed_str}")
        ellP = c0 + (P - m) @ a
        box_ub = -math.inf
        closed = True
        stop: str | None = None  # the search's budget or clock ran out on this box
        cand: list[np.ndarray] = []
        for sign, rho in ((1.0, rho_m), (-1.0, rho_p)):
            shift = sign * (am - c0)
            est_lb = float(np.max(sign * (NP - ellP))) + rho
            if est_lb > c_f:  # this side cannot be closed on this box: bisect without solving
                closed = False
                box_ub = max(box_ub, est_lb)
                continue
            tnet = tilted_network(net, a, sign, blo_, bhi_)
            bnds = interval_bounds(tnet, blo_, bhi_)
            try:
                # the interval bound, then the LP-tightened one; the MILP only if neither closes the side
                for tighten in (False, True):
                    if tighten:
                        bnds = lp_tightened_bounds(tnet, blo_, bhi_, initial=bnds)
                        counts["lps"] += 1
                    ub = bnds.output_upper + shift + rho + margin(bnds.output_upper, am, c0)
                    if ub <= c_f:
                        break
                    rem = time_limit - elapsed()
                    if rem <= 0:
                        stop = f"time limit {time_limit:g}s reached"
                        break
                else:
                    nodes_left = None if max_nodes is None else max_nodes - counts["nodes"]
                    if nodes_left is not None and nodes_left <= 0:
                        stop = f"MILP node budget {max_nodes} reached"
                    else:
                        ext, _ = network_extreme(tnet, bnds, sense="max", time_limit=max(rem, 1e-3), node_limit=nodes_left)
                        counts["nodes"] += max(1, ext.nodes or 0)
            except SolverError as exc:  # a solver failure is not a verdict
                logger.warning("MILP failed on a box: %s", exc)
                closed = False
                unresolved += 1
                continue
            if stop is not None:  # out of time or nodes: this box stays open, its candidates are still judged
                closed = False
                break
            if ub <= c_f:  # closed by a relaxation bound
                box_ub = max(box_ub, ub)
                continue
            counts["milps"] += 1
            if ext.point is not None:
                cand.append(np.asarray(ext.point, dtype=float))
            if ext.status == "node_limit" and max_nodes is not None and counts["nodes"] >= max_nodes:
                stop = f"MILP node budget {max_nodes} reached"
            if ext.status != "optimal" or ext.bound is None:
                closed = False
                unresolved += 1
                timed_out += ext.status == "time_limit"
                box_ub = max(box_ub, math.inf)
                continue
            top = ext.bound if ext.point_value is None else max(ext.bound, ext.point_value)
            ub = top + shift + rho + margin(top, am, c0, bnds.output_upper, bnds.output_lower)
            box_ub = max(box_ub, ub)
            if ub > c_f:
                closed = False
        for x in cand:
            if abs(float(ev.error_np(x[None, :])[0])) > c_f * (1 - candidate_slack):
                wit.offer(x)
        if refuted():
            return result("refuted", None, boxes, f"MILP candidate re-evaluates to error {float(wit.value):.9g} > {claimed_str}")
        if stop is not None:
            if cand:
                wit.ascend(np.array(cand), maxiter=30)
                if refuted():
                    return result("refuted", None, boxes, f"local ascent from a MILP candidate reaches error {float(wit.value):.9g} > {claimed_str}")
            return result("inconclusive", None, boxes, f"{stop} with {len(heap) + 1} open boxes")
        if closed:
            proven_upper = max(proven_upper, box_ub)
        else:
            if cand:
                wit.ascend(np.array(cand), maxiter=30)
                if refuted():
                    return result("refuted", None, boxes, f"local ascent from a MILP candidate reaches error {float(wit.value):.9g} > {claimed_str}")
            i = int(np.argmax(score)) if np.any(score > 0) else int(np.argmax(bhi_ - blo_))
            mid_i = (blo_[i] + bhi_[i]) / 2
            if not blo_[i] < mid_i < bhi_[i]:
                return result("inconclusive", None, boxes, "a box cannot be bisected further in floating point")
            lo2, hi2 = blo_.copy(), bhi_.copy()
            hi2[i] = mid_i
            lo2[i] = mid_i
            key = -box_ub
            heapq.heappush(heap, _SearchBox(key, next(seq), blo_.copy(), hi2))
            heapq.heappush(heap, _SearchBox(key, next(seq), lo2, bhi_.copy()))
        if progress is not None:
            top = -heap[0].key if heap else proven_upper
            progress(boxes, float(top), float(wit.value))
    if unresolved:
        clock = f" ({timed_out} stopped at the time limit {time_limit:g}s)" if timed_out else ""
        return result("inconclusive", None, boxes, f"{unresolved} solves did not end optimal{clock}")
    return result("verified", proven_upper, boxes,
                  f"every box of the partition ({boxes} examined) has a relaxation bound <= {claimed_str} "
                  f"(largest {proven_upper:.9g})")
