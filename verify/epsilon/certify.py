r"""The certified epsilon: branch and bound over boxes, published as the kernel's box tree.

Boxes are bisected at their midpoints along one input per split, so that the tree is exactly the
pre-order format of the trusted kernel (:meth:`verify.check.kernel.Certificate.check_epsilon`). On
each leaf the kernel recomputes the leaf's enclosure (first or second order, below); the search
here steers with floating-point imitations and then re-evaluates every leaf rigorously: a
first-order leaf with ``arb`` (outward rounding, the kernel's operations at the kernel's
precision, a Clarke enclosure never tighter than the kernel's), a second-order leaf by the
kernel's own rule (:class:`verify.check.LeafRules`), splitting again where the float steering was
short. The published epsilon is the largest rigorous leaf bound times :math:`1 + \text{margin}`
(:data:`~verify.numeric.tolerances.EPSILON_MARGIN`), rounded up to ``digits`` significant
decimals (:data:`~verify.numeric.tolerances.EPSILON_DIGITS`).

The lower bound is a witness :math:`\hat x` with :math:`|g(\hat x)| \ge L`, evaluated rigorously
(:mod:`verify.epsilon.witness`): sampled points, box midpoints, and local maximisation. The boxes
with the largest bounds are refined (in batches) until :math:`\varepsilon / L \le`
``target_ratio`` or the budget ends.

Leaf kinds and cost
-------------------
With ``rule="second"`` (the default) a box becomes a leaf of the cheapest kind that proves it: the
first-order enclosure of :mod:`verify.epsilon.enclosure` (one gradient enclosure, cheapest to
check) where it is below the threshold, else the second-order leaf of :mod:`verify.epsilon.taylor`
(a Taylor model of phi_u, the network exact on each activation piece of the box, checked at
about 0.1 ms per piece), else the box is split; split dimensions follow the first-order terms
:math:`|dg_i| r_i`, or the Taylor remainder's terms for a box whose second-order bound is lower.
The first-order enclosure alone is first order wherever a box straddles a ReLU kink (the Clarke
enclosure contains the gradients of both pieces), so such boxes had to be thin across the kink:
30,581 leaves for the shipped Quad1D network at ratio 1.01, against 84 with second-order leaves.
A proposal is abandoned beyond :data:`~verify.epsilon.taylor.MAX_PIECES` pieces (the box is then
split): in deep networks the pieces of a box multiply across layers.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from fractions import Fraction
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from flint import fmpq

from verify.epsilon.claim import error_bound_claim
from verify.epsilon.enclosure import BoxEvaluator
from verify.epsilon.inputs import (
    check_defined,
    check_margin,
    check_pair,
    check_positive,
    resolve_box,
)
from verify.epsilon.numbers import ExactNumber, arb_exact, fmpq_fraction, round_decimal
from verify.epsilon.program import EnclosureUndefined
from verify.epsilon.results import EpsilonResult, Progress, Status
from verify.epsilon.taylor import TaylorLeaves
from verify.epsilon.witness import Witness
from verify.errors import DomainError, InputError
from verify.network.core import ReluNetwork
from verify.numeric.defaults import (
    EPSILON_TARGET_RATIO,  # re-exported: the one definition
)
from verify.numeric.exact import exact_str
from verify.numeric.rounding import float_down, float_up
from verify.numeric.tolerances import (
    EPSILON_CLARKE_STABLE_TOL,
    EPSILON_DIGITS,
    EPSILON_MARGIN,
    EPSILON_MAX_LEVEL,
    EPSILON_STEER_MARGIN,
    EPSILON_WITNESS_BACKOFF,
)
from verify.parallel import Engine, InProcess, Shared

if TYPE_CHECKING:  # pragma: no cover
    from verify.model.model import FlatModel

logger = logging.getLogger(__name__)


__all__ = ["EPSILON_TARGET_RATIO", "certify_epsilon"]


class _Tree:
    """Bisection tree over dyadic sub-boxes of [lo0, hi0]; boxes are (level, index) per input.

    A box at levels ``lev`` and indices ``idx`` is, along input ``i``,
    ``[lo0_i + w0_i idx_i 2^-lev_i, lo0_i + w0_i (idx_i + 1) 2^-lev_i]``; node ``n`` has split
    dimension ``dim[n]`` (-1 for a leaf) and children ``left[n]``, ``left[n] + 1``.
    """

    def __init__(self, lo: list[Fraction], hi: list[Fraction]) -> None:
        self.lo0, self.hi0 = lo, hi
        self.w0 = [b - a for a, b in zip(lo, hi)]
        self.lo0f = np.array([float(x) for x in lo])
        self.w0f = np.array([float(x) for x in self.w0])
        self.lo0q = [fmpq(x.numerator, x.denominator) for x in lo]
        self.w0q = [fmpq(x.numerator, x.denominator) for x in self.w0]
        self.dim: list[int] = [-1]
        self.left: list[int] = [-1]
        self.taylor: dict[int, dict[str, Any]] = {}  # node -> its second-order leaf

    def split(self, node: int, i: int) -> tuple[int, int]:
        left = len(self.dim)
        self.taylor.pop(node, None)
        self.dim[node] = i
        self.left[node] = left
        self.dim += [-1, -1]
        self.left += [-1, -1]
        return left, left + 1

    def floats(self, lev: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        scale = np.ldexp(1.0, -lev)
        lo = self.lo0f + self.w0f * idx * scale
        hi = self.lo0f + self.w0f * (idx + 1) * scale
        return lo, hi

    def exact(self, lev: Sequence[int], idx: Sequence[int]) -> tuple[list[fmpq], list[fmpq]]:
        """Exact endpoints (flint ``fmpq``) of the box ``(lev, idx)``."""
        lo, hi = [], []
        for a, w, j, k in zip(self.lo0q, self.w0q, idx, lev):
            den = 1 << int(k)
            lo.append(a + w * fmpq(int(j), den))
            hi.append(a + w * fmpq(int(j) + 1, den))
        return lo, hi

    def graft(self, node: int, entries: Sequence[Any]) -> None:
        """Replace the leaf ``node`` by a subtree given in pre-order (split dimensions, ``-1`` for a
        first-order leaf, a second-order leaf's object)."""
        stack = [node]
        for e in entries:
            n = stack.pop()
            if isinstance(e, dict):
                self.taylor[n] = e
            elif e == -1:
                self.taylor.pop(n, None)
            else:
                a, b = self.split(n, int(e))
                stack.append(b)
                stack.append(a)
        if stack:
            raise AssertionError("graft: the subtree does not tile its box")

    def preorder(self) -> list[int | dict[str, Any]]:
        out: list[int | dict[str, Any]] = []
        stack = [0]
        while stack:
            n = stack.pop()
            out.append(self.taylor.get(n, self.dim[n]))
            if self.dim[n] >= 0:
                stack.append(self.left[n] + 1)
                stack.append(self.left[n])
        return out


def _children(lev: np.ndarray, idx: np.ndarray, dims: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(lev, idx) of the lower and upper halves of boxes split along ``dims``."""
    n = np.arange(lev.shape[0])
    lev2 = lev.copy()
    lev2[n, dims] += 1
    idx_lo = idx.copy()
    idx_lo[n, dims] *= 2
    idx_hi = idx_lo.copy()
    idx_hi[n, dims] += 1
    return lev2, idx_lo, lev2.copy(), idx_hi


class _Context:
    """What a worker needs for the boxes of one error-bound search (built once per process)."""

    def __init__(self, model: FlatModel, net: ReluNetwork, lo: list[Fraction], hi: list[Fraction],
                 clarke_tol: float, stable_tol: float, rule: str, steer_margin: float, max_level: int) -> None:
        self.ev = BoxEvaluator(model, net, clarke_tol=clarke_tol)
        self.tl = TaylorLeaves(self.ev, error_bound_claim(model, net, "0", [-1]), stable_tol=stable_tol) if rule == "second" else None
        self.geom = _Tree(lo, hi)
        self.steer_margin = steer_margin
        self.max_level = max_level


#: Estimated seconds to steer one box (float bounds; more with second-order proposals), and to
#: evaluate one leaf rigorously: sizes the work units of a parallel engine, never the answer.
_STEER_COST = 2e-4
_LEAF_COST = 3e-3


def _steer(ctx: _Context, item: tuple[np.ndarray, np.ndarray, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[int, Any]]:
    """Float bounds of boxes ``(flo, fhi)``: first order; where that is above ``T``, second order if
    it is lower (then a proposed second-order leaf, returned by row, and its remainder's terms as
    the split scores)."""
    flo, fhi, T = item
    ev, tl, steer_margin = ctx.ev, ctx.tl, ctx.steer_margin
    bnd, gmid, terms, grad_rad = ev.bounds_np(flo, fhi)
    bnd = np.where(np.isnan(bnd), np.inf, bnd)
    proposals: dict[int, Any] = {}
    if tl is not None:
        o = np.flatnonzero(bnd * (1.0 + steer_margin) > T)
        if o.size:
            b2, leaves2 = tl.estimate(flo[o], fhi[o], grad_rad[o], limit=T / (1.0 + steer_margin))
            better = np.flatnonzero((b2 < bnd[o]) & np.array([lf is not None for lf in leaves2], dtype=bool))
            for k in better:
                proposals[int(o[k])] = leaves2[k]
            ob = o[better]
            bnd[ob] = b2[better]
            terms[ob] = np.where(np.isfinite(grad_rad[ob]), grad_rad[ob], 0.0) * (fhi[ob] - flo[ob]) / 2
    return bnd, gmid, terms, proposals


class _LeafResult:
    """A leaf of the steering phase after the rigorous pass: its subtree (pre-order: a split
    dimension, ``-1`` for a first-order leaf, a second-order leaf's object), the splits it took,
    its largest rigorous bound (first in pre-order) and where, or ``None`` where the enclosure
    stays undefined."""

    __slots__ = ("entries", "splits", "bound", "where", "undefined", "refused")

    def __init__(self) -> None:
        self.entries: list[Any] = []
        self.splits = 0
        self.bound: Fraction | None = None
        self.where: tuple[list[int], list[int]] | None = None
        self.undefined: tuple[list[int], list[int]] | None = None
        self.refused = False  # a split was wanted and refused for lack of room


def _rigorous(ctx: _Context, item: tuple[list[int], list[int], Any, bytes | None, Fraction, int]) -> _LeafResult:
    """The rigorous bound of one leaf (first order with ``arb``, or the kernel's second-order rule),
    splitting it depth first, at most ``room`` times, where the float steering was short."""
    lv0, ix0, leaf0, pat0, T_q, room = item
    ev, tl, geom, max_level = ctx.ev, ctx.tl, ctx.geom, ctx.max_level
    out = _LeafResult()

    def first_order(blo: list[fmpq], bhi: list[fmpq], pat: bytes) -> Fraction | None:
        try:
            return arb_exact(ev.leaf_bound_arb(blo, bhi, pat).upper())
        except EnclosureUndefined:
            return None

    def second_order(blo: list[fmpq], bhi: list[fmpq], leaf: dict[str, Any] | None) -> Fraction | None:
        if tl is None or leaf is None:
            return None
        try:
            return tl.rigorous(blo, bhi, leaf)
        except EnclosureUndefined:
            return None

    def better(a: Fraction | None, b: Fraction | None) -> bool:
        """``a`` is a bound and no worse than ``b`` (None: no bound)."""
        return a is not None and (b is None or a <= b)

    stack: list[tuple[list[int], list[int], Any, bytes | None]] = [(lv0, ix0, leaf0, pat0)]
    while stack:
        lv, ix, leaf, pat = stack.pop()
        flo, fhi = geom.floats(np.array([lv]), np.array([ix]))
        if pat is None:
            pat = ev.clarke_patterns(flo, fhi)[0].tobytes()
        blo, bhi = geom.exact(lv, ix)
        floats = None  # ev.bounds_np of this box, computed once if needed
        if leaf is not None:  # proposed second order: the kernel's bound, else first order if lower
            ub_q = second_order(blo, bhi, leaf)
            if ub_q is None or ub_q > T_q:
                ub1 = first_order(blo, bhi, pat)
                if better(ub1, ub_q):
                    ub_q = ub1
                    leaf = None
        else:
            ub_q = first_order(blo, bhi, pat)
            if (ub_q is None or ub_q > T_q) and tl is not None:
                floats = ev.bounds_np(flo, fhi)
                cand = tl.estimate(flo, fhi, floats[3])[1][0]
                ub2 = second_order(blo, bhi, cand)
                if better(ub2, ub_q):
                    ub_q = ub2
                    leaf = cand
        if ub_q is None or ub_q > T_q:
            lva = np.array(lv)
            if ub_q is not None:
                _, _, trm, grad_rad = floats if floats is not None else ev.bounds_np(flo, fhi)
                if leaf is not None:
                    trm = grad_rad * (fhi - flo) / 2
                score = np.where(np.isfinite(trm[0]), trm[0], 0.0)
            else:
                score = -lva.astype(float)  # the coarsest side
            score = np.where(lva >= max_level, -np.inf, score)
            if np.isfinite(score.max()):
                if out.splits < room:
                    i = int(np.argmax(score))
                    out.entries.append(i)
                    out.splits += 1
                    lv2 = list(lv)
                    lv2[i] += 1
                    ixa = list(ix)
                    ixa[i] *= 2
                    ixb = list(ixa)
                    ixb[i] += 1
                    stack.append((lv2, ixb, None, None))
                    stack.append((lv2, ixa, None, None))
                    continue
                out.refused = True
        if ub_q is None:
            out.undefined = (list(lv), list(ix))
            return out
        out.entries.append(leaf if leaf is not None else -1)
        if out.bound is None or ub_q > out.bound:
            out.bound, out.where = ub_q, (list(lv), list(ix))
    return out


def certify_epsilon(
    model: FlatModel,
    net: ReluNetwork,
    *,
    lower: Sequence[ExactNumber] | None = None,
    upper: Sequence[ExactNumber] | None = None,
    target_ratio: float = EPSILON_TARGET_RATIO,
    max_leaves: int = 60000,
    time_limit: float | None = None,
    seed: int = 0,
    progress: Progress | None = None,
    margin: float = EPSILON_MARGIN,
    digits: int = EPSILON_DIGITS,
    witness_backoff: float = EPSILON_WITNESS_BACKOFF,
    steer_margin: float = EPSILON_STEER_MARGIN,
    clarke_tol: float = EPSILON_CLARKE_STABLE_TOL,
    max_level: int = EPSILON_MAX_LEVEL,
    rule: Literal["first", "second"] = "second",
    engine: Engine | None = None,
) -> EpsilonResult:
    r"""A certified upper bound of :math:`\sup_{Z_w} |\varphi_u/u_s - N|` as a kernel box tree.

    Parameters
    ----------
    model
        The flat model (its target ``phi_u/u_scale`` and, by default, its workspace).
    net
        The network; its inputs must be the model's network inputs, in order.
    lower, upper
        The box to tile (default: the workspace ``model.workspace_exact``); exact numbers
        (floats are their binary value, strings their decimal).
    target_ratio
        Stop refining when ``epsilon / lower <= target_ratio`` (> 1; default
        :data:`~verify.epsilon.certify.EPSILON_TARGET_RATIO`).
    max_leaves
        Budget of leaves of the tree.
    time_limit
        Seconds for the refinement (the final rigorous pass over the leaves is not cut short);
        ``None`` (default): none, the refinement stops at ``target_ratio`` or ``max_leaves``, so
        that the tree is the same on any machine. A refinement the clock stops depends on the
        machine's speed (the tree, epsilon, the certificate). Until 2026-12-20 the default was
        120 s.
    seed
        Seed of the witness sampling.
    progress
        Called as ``progress(leaves, upper, lower)`` after every refinement round.
    margin
        Relative margin between the largest rigorous leaf bound and the published epsilon
        (:data:`~verify.numeric.tolerances.EPSILON_MARGIN`; larger is safer).
    digits
        Significant decimals of the published epsilon, rounded up
        (:data:`~verify.numeric.tolerances.EPSILON_DIGITS`).
    witness_backoff
        Relative back-off of the published witness value below its rigorous lower bound
        (:data:`~verify.numeric.tolerances.EPSILON_WITNESS_BACKOFF`; larger is safer).
    steer_margin
        Relative margin of the float steering below the leaf threshold
        (:data:`~verify.numeric.tolerances.EPSILON_STEER_MARGIN`; costs or saves leaves only).
    clarke_tol
        Tolerance of the phase classification of the Clarke enclosure
        (:data:`~verify.numeric.tolerances.EPSILON_CLARKE_STABLE_TOL`; larger is safer).
    max_level
        Deepest bisection level per input (:data:`~verify.numeric.tolerances.EPSILON_MAX_LEVEL`).
    rule
        ``"second"`` (default): each leaf is first order (:mod:`verify.epsilon.enclosure`) where
        that suffices, else second order (:mod:`verify.epsilon.taylor`), else the box is split;
        ``"first"``: first-order leaves only (the rule of certificates before 2026-12).
    engine
        Where the boxes are evaluated (:mod:`verify.parallel`; default in process). The tree,
        the epsilon and every other output are the same on any engine.

    Returns
    -------
    EpsilonResult
        ``status='target_met'`` when the ratio was reached, else ``'budget_exhausted'`` (the bound
        is still certified, just looser).

    Raises
    ------
    DomainError
        If phi_u is (or cannot be proven) defined on the whole box.
    DimensionError, InputError
        Inputs that do not match the model, a malformed box or option.
    """
    t0 = time.perf_counter()
    check_pair(model, net)
    if not (isinstance(target_ratio, (int, float)) and not isinstance(target_ratio, bool) and target_ratio > 1 and math.isfinite(target_ratio)):
        raise InputError(f"target_ratio: expected a finite number > 1, found {target_ratio!r}")
    check_positive("max_leaves", max_leaves, integer=True)
    if time_limit is not None:
        check_positive("time_limit", time_limit)
    check_margin("margin", margin)
    check_positive("digits", digits, integer=True)
    check_margin("witness_backoff", witness_backoff)
    check_margin("steer_margin", steer_margin)
    check_margin("clarke_tol", clarke_tol)
    check_positive("max_level", max_level, integer=True)
    if rule not in ("first", "second"):
        raise InputError(f"rule: expected 'first' or 'second', found {rule!r}")
    lo, hi = resolve_box(model, lower, upper)
    check_defined(model, lo, hi)
    eng = engine if engine is not None else InProcess()
    recipe = (model, net, lo, hi, clarke_tol, clarke_tol, rule, steer_margin, max_level)
    ctx = _Context(*recipe)
    shared = Shared.of(ctx, _Context, *recipe)
    ev, tl = ctx.ev, ctx.tl
    d = ev.d
    rng = np.random.default_rng(seed)
    wit = Witness(model, net, ev, lo, hi)
    wit.initial(rng)
    logger.debug("initial witness %.9g at %s (%.2fs)", wit.value_f, wit.point, time.perf_counter() - t0)

    # published epsilon <= U (1 + margin)(1 + 10^(1 - digits)): keep leaves below the threshold
    slack = (1.0 + margin) * (1.0 + 10.0 ** (1 - digits))

    def threshold() -> float:
        return wit.value_f * target_ratio / slack

    tree = _Tree(lo, hi)
    lev = np.zeros((1, d), dtype=np.int64)
    idx = np.zeros((1, d), dtype=np.int64)
    node = np.zeros(1, dtype=np.int64)
    done: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []  # (lev, idx, node, bound)
    n_float = 0
    budget_hit = False

    steer_cost = [_STEER_COST]  # seconds per box of the last round run in process

    def evaluate(lev_: np.ndarray, idx_: np.ndarray, node_: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Float bounds of boxes (:func:`_steer`, in pieces on the engine); the proposed
        second-order leaves are recorded on the tree."""
        flo, fhi = tree.floats(lev_, idx_)
        t = time.perf_counter()
        cost = steer_cost[0]
        parts = eng.pieces(flo.shape[0], cost)
        res = eng.map(_steer, shared, [(flo[p:q], fhi[p:q], T) for p, q in parts],
                      cost=cost * flo.shape[0] / len(parts))
        if len(parts) == 1:  # measured in process: where the next rounds run (never what they compute)
            steer_cost[0] = max(_STEER_COST, (time.perf_counter() - t) / max(flo.shape[0], 1))
        for (p, _), (_, _, _, proposals) in zip(parts, res):
            for k, leaf in proposals.items():
                tree.taylor[int(node_[p + k])] = leaf
        if len(res) == 1:
            return res[0][0], res[0][1], res[0][2]
        return (np.concatenate([r[0] for r in res]), np.concatenate([r[1] for r in res]),
                np.concatenate([r[2] for r in res]))

    bound, gmid, terms = evaluate(lev, idx, node, threshold())
    n_float += 1
    n_leaves = 1
    rounds = 0
    while True:
        T = threshold()
        over = bound * (1.0 + steer_margin) > T
        if not over.all():
            keep = ~over
            done.append((lev[keep], idx[keep], node[keep], bound[keep]))
            lev, idx, node, bound, gmid, terms = lev[over], idx[over], node[over], bound[over], gmid[over], terms[over]
        if progress is not None:
            top = max([float(bound.max()) if bound.size else 0.0] + [float(b[3].max()) for b in done if b[3].size])
            progress(n_leaves, top, wit.value_f)
        if bound.size == 0:
            break
        if (time_limit is not None and time.perf_counter() - t0 > time_limit) or n_leaves >= max_leaves:
            budget_hit = True
            break
        # split the worst boxes first, within the leaf budget
        room = max_leaves - n_leaves
        if bound.size > room:
            order = np.argsort(-bound)
            sel, rest = order[:room], order[room:]
            done.append((lev[rest], idx[rest], node[rest], bound[rest]))
            lev, idx, node, bound, terms = lev[sel], idx[sel], node[sel], bound[sel], terms[sel]
        # split dimension: the largest term |dg_i| r_i (any, for a box that may be undefined)
        t_ = np.where(np.isfinite(terms), terms, 0.0)
        t_ = np.where(lev >= max_level, -1.0, t_)
        widths = tree.w0f * np.ldexp(1.0, -lev)
        dims = np.where(np.isfinite(bound), np.argmax(t_, axis=1), np.argmax(np.where(lev >= max_level, -1.0, widths / tree.w0f), axis=1))
        dead = lev[np.arange(lev.shape[0]), dims] >= max_level
        if dead.any():
            done.append((lev[dead], idx[dead], node[dead], bound[dead]))
            lev, idx, node, bound, dims = lev[~dead], idx[~dead], node[~dead], bound[~dead], dims[~dead]
            if bound.size == 0:
                break
        lev_a, idx_a, lev_b, idx_b = _children(lev, idx, dims)
        kids = [tree.split(int(nd), int(i)) for nd, i in zip(node, dims)]
        node_a = np.array([k[0] for k in kids], dtype=np.int64)
        node_b = node_a + 1
        lev = np.vstack([lev_a, lev_b])
        idx = np.vstack([idx_a, idx_b])
        node = np.concatenate([node_a, node_b])
        bound, gmid, terms = evaluate(lev, idx, node, threshold())
        n_float += bound.size
        n_leaves += bound.size // 2
        rounds += 1
        # witnesses from the midpoints of the new boxes
        if gmid.size:
            g = np.where(np.isfinite(gmid), gmid, -1.0)
            k = int(np.argmax(g))
            if g[k] > wit.value_f:
                flo, fhi = tree.floats(lev[k:k + 1], idx[k:k + 1])
                m = ((flo + fhi) / 2)[0]
                if wit.offer(m):
                    wit.ascend(m[None, :], maxiter=30)
    if bound.size:
        done.append((lev, idx, node, bound))
    logger.debug("steering: %d rounds, %d leaves, %d float evaluations, witness %.9g (%.2fs)",
                 rounds, n_leaves, n_float, wit.value_f, time.perf_counter() - t0)

    # ---- rigorous pass over every leaf, with repair splits where the float steering was short
    all_lev = np.vstack([b[0] for b in done])
    all_idx = np.vstack([b[1] for b in done])
    all_node = np.concatenate([b[2] for b in done])
    all_bound = np.concatenate([b[3] for b in done])
    order = np.argsort(all_bound)  # the stack pops the worst first
    all_lev, all_idx, all_node = all_lev[order], all_idx[order], all_node[order]
    flo, fhi = tree.floats(all_lev, all_idx)
    patterns = ev.clarke_patterns(flo, fhi)
    T_q = Fraction(threshold())
    worst: tuple[Fraction, list[fmpq], list[fmpq]] | None = None
    n_rig = 0
    # in the pop order of a stack of the leaves: the worst first
    room0 = 0 if budget_hit else max(0, max_leaves - n_leaves)
    items = [(all_lev[k].tolist(), all_idx[k].tolist(), tree.taylor.get(int(all_node[k])), patterns[k].tobytes(), T_q, room0)
             for k in range(all_node.size - 1, -1, -1)]
    nodes = all_node[::-1]
    results = eng.map(_rigorous, shared, items, cost=_LEAF_COST)
    for k, (item, r) in enumerate(zip(items, results)):
        room = 0 if budget_hit else max(0, max_leaves - n_leaves)
        if r.splits > room:  # the leaves before this one used the room this one was given
            r = _rigorous(ctx, item[:5] + (room,))
        if r.undefined is not None:
            blo, bhi = tree.exact(*r.undefined)
            mid = [float((p + q) / 2) for p, q in zip(blo, bhi)]
            raise DomainError(
                f"{model.source}: phi_u: its enclosure may be undefined on the box around "
                f"({', '.join(f'{n}={v:.9g}' for n, v in zip(model.network_inputs, mid))}) even after bisection"
            )
        tree.graft(int(nodes[k]), r.entries)
        n_leaves += r.splits
        n_rig += 1 + 2 * r.splits
        assert r.bound is not None and r.where is not None
        if worst is None or r.bound > worst[0]:
            worst = (r.bound, *tree.exact(*r.where))
    assert worst is not None
    U = worst[0]
    eps_str = round_decimal(U * Fraction(1 + margin), digits, up=True)
    eps_q = Fraction(eps_str)
    lower_q = wit.value * (1 - Fraction(witness_backoff))
    lower_f = float_down(lower_q) if lower_q > 0 else 0.0
    ratio = float(eps_q / Fraction(lower_f)) if lower_f > 0 else math.inf
    status: Status = "target_met" if ratio <= target_ratio else "budget_exhausted"
    seconds = time.perf_counter() - t0
    tree_list = tree.preorder()
    leaves = sum(1 for t in tree_list if isinstance(t, dict) or t == -1)
    logger.info("epsilon %s (witness %.9g, ratio %.5f, %d leaves, %s, %.2fs)", eps_str, lower_f, ratio, leaves, status, seconds)
    return EpsilonResult(
        epsilon=eps_str,
        epsilon_float=float(eps_q),
        lower=lower_f,
        witness=wit.point,
        tree=tuple(tree_list),
        leaves=leaves,
        ratio=ratio,
        status=status,
        seconds=seconds,
        worst_lower=tuple(float(fmpq_fraction(x)) for x in worst[1]),
        worst_upper=tuple(float(fmpq_fraction(x)) for x in worst[2]),
        worst_bound=float_up(U),
        box_lower=tuple(exact_str(x) for x in lo),
        box_upper=tuple(exact_str(x) for x in hi),
        inputs=tuple(model.network_inputs),
        target_ratio=float(target_ratio),
        evaluations=(n_float, n_rig),
    )
