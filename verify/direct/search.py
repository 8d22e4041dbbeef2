r"""The largest level certified directly on phi_u (:func:`direct_level`).

It first casts rays (:func:`verify.direct.raycast.ray_cast_limit`) for a refuted level, then

``best_first`` (default)
    one branch and bound over the root box of the refuted level ``c``: every box whose rigorous
    lower bound :math:`L(B)` of :math:`z'Pz` is below the target :math:`c (1 - \text{rel\_tol})` is
    resolved (inside, or split), so every level below the smallest :math:`L(B)` of the leaves that
    are not inside is proven, with the tree of the leaves (the others are ``outside`` for such a
    level). Boxes are independent given ``c``, so the tree is explored depth first by pieces on
    any engine (:meth:`verify.parallel.Engine.explore`), the same tree on every one; probed
    counterexamples lower the refuted level at the end. This is the tree of a best-first search
    ordered by :math:`L(B)` whenever no counterexample lowers ``c`` on the way (the ray cast's
    refuting point is almost always the final one). A tree of more than ``max_boxes`` splits is
    instead built best first within that budget, in rounds of :data:`DIRECT_BATCH` boxes
    (smallest bounds first, counterexamples applied as they come).
``bisection``
    bisection on the level, one fixed-level branch and bound
    (:func:`verify.direct.fixed.branch_and_bound`) per step.

Both return a proven lower level (with its tree) and a refuted upper level (with the counterexample).
"""

from __future__ import annotations

import heapq
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING, Any

import numpy as np

from verify.direct.enclosure import DirectProblem, lower_below
from verify.direct.fixed import DIRECT_MAX_BOXES, branch_and_bound, split_dimension
from verify.direct.raycast import RAY_DIRECTIONS, ray_cast_limit, refuting_point
from verify.direct.results import Counterexample, DirectCheck, DirectResult, RayCastResult
from verify.errors import InputError, SolverError, Verdict
from verify.parallel import HOLE, Engine, InProcess, Shared, split_forest

if TYPE_CHECKING:  # pragma: no cover
    from verify.gains import Gain
    from verify.model import FlatModel

__all__ = ["direct_level"]

logger = logging.getLogger(__name__)


@dataclass
class _Node:
    lo: np.ndarray
    hi: np.ndarray
    depth: np.ndarray
    L: float  # a rigorous lower bound of z'Pz on the box (a double below the exact arb bound)
    z0: np.ndarray
    split: int = -1
    kind: str = "outside"
    children: tuple[int, int] | None = None


#: Boxes resolved per round of the best-first search: the round's boxes are evaluated independently
#: (on any engine) and merged in the order they left the heap, so the tree does not depend on the
#: engine. Fixed, not a function of the workers: it is part of what the search computes.
DIRECT_BATCH = 1024
#: Estimated seconds of one box (enclosure, probes, two child bounds): sizes work units only.
_BOX_COST = 7e-4


def _qmin(D: DirectProblem, lo: np.ndarray, hi: np.ndarray) -> tuple[float, np.ndarray]:
    L, z0 = D.qmin(lo, hi)
    return lower_below(L), z0


def _direct_problem(model: FlatModel, gain: Gain) -> DirectProblem:
    return DirectProblem(model, gain)


_Child = tuple[np.ndarray, np.ndarray, np.ndarray, float, np.ndarray]  # lo, hi, depth, L, z0


def _resolve(D: DirectProblem, item: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float, np.ndarray]
             ) -> tuple[str, Counterexample | None, int, list[_Child]]:
    """One box: ``inside``, or its best counterexample below the refuted level ``c_ref``, its split
    dimension and its two children, lower half first, each with its own bound (``k = -1``: cannot
    be split)."""
    lo, hi, z0, depth, c_ref, root_w = item
    inside, pm, mags = D.inside_leaf(lo, hi)  # the kernel's own rule closes it (DirectProblem.inside_leaf)
    if inside:
        return "inside", None, -1, []
    best: Counterexample | None = None
    mid = 0.5 * (lo + hi)
    for p, pre in ((mid, pm), (z0, None)):
        if pre is not None and not D.outside(pre):
            continue
        if pre is None and not D.violated_float(p[None, :])[0]:
            continue
        q = D.q_exact(p)
        if q < Fraction(c_ref):
            c2 = D.counterexample(p)
            if c2 is not None and c2.q < c_ref:
                best, c_ref = c2, c2.q
    k = split_dimension(lo, hi, root_w, mags, D.P, D.u_bar, c_ref, depth, max_depth=D.max_depth)
    if k < 0:
        return "open", best, -1, []
    d2 = depth.copy()
    d2[k] += 1
    hi_l = hi.copy()
    hi_l[k] = mid[k]
    lo_r = lo.copy()
    lo_r[k] = mid[k]
    # the child's own bound (not max with the parent's): a replay recomputes exactly this one
    return "split", best, k, [(clo, chi, d2, *_qmin(D, clo, chi)) for clo, chi in ((lo, hi_l), (lo_r, hi))]


def _best_first(D: DirectProblem, cx: Counterexample, rel_tol: float, max_boxes: int,
                progress: Callable[[float], None] | None, engine: Engine, shared: Shared[DirectProblem],
                ) -> tuple[float, Counterexample, int, list[_Node], np.ndarray, np.ndarray]:
    c_ref = cx.q
    rlo, rhi = D.root_box(c_ref)
    root_w = rhi - rlo
    L0, z00 = _qmin(D, rlo, rhi)
    nodes = [_Node(rlo, rhi, np.zeros(D.n, dtype=int), L0, z00)]
    heap: list[tuple[float, int]] = [(L0, 0)]
    boxes = 0
    stop_reason = "gap"
    last_report = 0
    while heap:
        # the round: the boxes with the smallest bounds below the target, within the budget
        batch: list[int] = []
        while heap and len(batch) < DIRECT_BATCH and boxes + len(batch) < max_boxes:
            if heap[0][0] >= c_ref * (1.0 - rel_tol):
                break
            batch.append(heapq.heappop(heap)[1])
        if not batch:
            if heap and heap[0][0] < c_ref * (1.0 - rel_tol):
                stop_reason = "budget"
            break
        items = [(nodes[i].lo, nodes[i].hi, nodes[i].z0, nodes[i].depth, c_ref, root_w) for i in batch]
        results = engine.map(_resolve, shared, items, cost=_BOX_COST)
        for pos, (idx, (kind, c2, k, kids)) in enumerate(zip(batch, results)):
            node = nodes[idx]
            if c2 is not None and c2.q < c_ref:
                cx, c_ref = c2, c2.q
                logger.debug("direct: counterexample at level %.10g", c_ref)
            if kind == "open":
                # cannot split: this box caps the certified level at its bound; keep it and the
                # rest of the round open
                stop_reason = "depth"
                for i in batch[pos:]:
                    heapq.heappush(heap, (nodes[i].L, i))
                break
            boxes += 1
            if kind == "inside":
                node.kind = "inside"
                continue
            node.split = k
            ids = []
            for clo, chi, d2, Lc, zc in kids:
                nodes.append(_Node(clo, chi, d2, Lc, zc))
                ids.append(len(nodes) - 1)
                heapq.heappush(heap, (Lc, ids[-1]))
            node.children = (ids[0], ids[1])
        else:
            if progress is not None and heap and boxes - last_report >= 1000:
                last_report = boxes
                progress(min(1.0, heap[0][0] / c_ref))
            continue
        break
    # every open leaf has L >= Lmin; certify strictly below it
    cert = min((L for L, _ in heap), default=c_ref)
    cert = min(cert, math.nextafter(c_ref, -math.inf))
    logger.debug("direct best-first: stopped on %s after %d boxes", stop_reason, boxes)
    return cert, cx, boxes, nodes, rlo, rhi


#: Entries (nodes) of one piece of the direct tree on a parallel engine (about 500 boxes,
#: 0.3 s); in process the tree is one piece.
DIRECT_PIECE = 1000


def _explore(D: DirectProblem, item: tuple[tuple[np.ndarray, np.ndarray, float, np.ndarray, np.ndarray], float, float, float, np.ndarray]
             ) -> tuple[list[Any], list[Any]]:
    """The subtrees of a forest of boxes with every box below ``target`` resolved, depth first,
    against the fixed refuted level ``c_ref`` (:func:`_resolve`); at most ``budget`` entries, the
    rest as holes, each a forest (:meth:`verify.parallel.Engine.explore`). Entries: ``(k, cx)`` for a split along ``k``,
    ``("inside", L, None)``, ``("outside", L, None)`` (not below the target) and ``("stuck", L, cx)``
    (below it but cannot be split), with ``cx`` the box's best counterexample or None."""
    forest, budget, c_ref, target, root_w = item
    out: list[Any] = []
    stack = forest[::-1]
    while stack:
        if len(out) >= budget:
            holes = split_forest(stack[::-1])
            out += [HOLE] * len(holes)
            return out, [(h, budget, c_ref, target, root_w) for h in holes]
        lo, hi, L, z0, depth = stack.pop()
        if L >= target:
            out.append(("outside", L, None))
            continue
        kind, cx, k, kids = _resolve(D, (lo, hi, z0, depth, c_ref, root_w))
        if kind == "inside":
            out.append(("inside", L, None))
            continue
        if kind == "open":
            out.append(("stuck", L, cx))
            continue
        out.append((k, cx))
        for clo, chi, d2, Lc, zc in reversed(kids):  # the lower half on top: explored first
            stack.append((clo, chi, Lc, zc, d2))
    return out, []


def _run_depth_first(D: DirectProblem, cx: Counterexample, rel_tol: float, max_boxes: int,
                     progress: Callable[[float], None] | None, engine: Engine, shared: Shared[DirectProblem],
                     ) -> tuple[float, Counterexample, int, list[int], list[str], np.ndarray, np.ndarray]:
    """Every box whose bound is below ``c (1 - rel_tol)`` resolved, for the ray cast's refuted
    level ``c``, explored by pieces on the engine: the tree the best-first search builds when no
    counterexample lowers ``c`` on the way. Beyond ``max_boxes`` splits, the best-first rounds
    within that budget (:func:`_best_first`)."""
    c_ref = cx.q
    rlo, rhi = D.root_box(c_ref)
    root_w = rhi - rlo
    L0, z00 = _qmin(D, rlo, rhi)
    target = c_ref * (1.0 - rel_tol)
    limit = 2 * max_boxes + 1  # entries of a binary tree with max_boxes splits
    root = ([(rlo, rhi, L0, z00, np.zeros(D.n, dtype=int))], limit + 1, c_ref, target, root_w)
    entries: list[Any] | None
    if isinstance(engine, InProcess):
        entries, holes = _explore(D, root)
        if holes:
            entries = None
    else:
        try:
            entries = engine.explore(_explore, shared, [(root[0], DIRECT_PIECE, *root[2:])], limit=limit,
                                     progress=None if progress is None else (lambda d, t: progress(min(0.99, d / max(t, 1)))))[0]
        except SolverError:
            entries = None
    if entries is None:  # over the budget: the best-first rounds choose which boxes it buys
        logger.debug("direct: more than %d splits below the target; best-first within the budget", max_boxes)
        return _run_best_first(D, cx, rel_tol, max_boxes, progress, engine, shared)
    tree: list[int] = []
    kinds: list[str] = []
    boxes = 0
    cert = math.inf
    for e in entries:
        c2 = e[1] if isinstance(e[0], int) else e[2]
        if c2 is not None and c2.q < cx.q:
            cx = c2
            logger.debug("direct: counterexample at level %.10g", cx.q)
        if isinstance(e[0], int):
            tree.append(e[0])
            boxes += 1
            continue
        tree.append(-1)
        kinds.append("inside" if e[0] == "inside" else "outside")
        boxes += e[0] != "outside"
        if e[0] != "inside":
            cert = min(cert, e[1])
    cert = min(cert, math.nextafter(cx.q, -math.inf))
    return cert, cx, boxes, tree, kinds, rlo, rhi


def _serialise(nodes: list[_Node]) -> tuple[list[int], list[str]]:
    tree: list[int] = []
    kinds: list[str] = []
    stack = [0]
    while stack:
        node = nodes[stack.pop()]
        if node.children is None:
            tree.append(-1)
            kinds.append(node.kind)
        else:
            tree.append(node.split)
            stack.append(node.children[1])
            stack.append(node.children[0])
    return tree, kinds


def direct_level(
    model: FlatModel,
    gain: Gain,
    *,
    rel_tol: float = 1e-3,
    method: str = "best_first",
    max_boxes: int = DIRECT_MAX_BOXES,
    directions: int = RAY_DIRECTIONS,
    seed: int = 0,
    ray: RayCastResult | None = None,
    progress: Callable[[float], None] | None = None,
    engine: Engine | None = None,
) -> DirectResult:
    """The largest level certified directly on phi_u, with a refuted level within ``rel_tol`` above.

    Parameters
    ----------
    model, gain
        The flat model and the gain.
    rel_tol
        Target relative gap (refuted - certified) / refuted, in (0, 1).
    method
        ``'best_first'`` (one branch and bound ordered by the boxes' bounds of z'Pz) or
        ``'bisection'`` (fixed-level branch and bound per bisection step); see the module docstring.
    max_boxes
        Box budget (of the whole search for ``best_first``, per step for ``bisection``). Running out
        leaves a larger gap (``converged`` False), never an unsound level.
    directions, seed
        Ray casting (:func:`ray_cast_limit`); ignored when ``ray`` is given.
    ray
        A precomputed ray-casting result.
    progress
        Called with a fraction in [0, 1] now and then.
    engine
        Where the boxes of each best-first round are resolved (:mod:`verify.parallel`; default in
        process); the result is the same on any engine.

    Returns
    -------
    DirectResult
    """
    t0 = time.perf_counter()
    if not (isinstance(rel_tol, float) and 0 < rel_tol < 1):
        raise InputError(f"rel_tol: expected a float in (0, 1), found {rel_tol!r}")
    if method not in _METHODS:
        raise InputError(f"method: expected one of {', '.join(_METHODS)}, found {method!r}")
    if not (isinstance(max_boxes, int) and max_boxes >= 1):
        raise InputError(f"max_boxes: expected an integer >= 1, found {max_boxes!r}")
    D = DirectProblem(model, gain)
    if ray is None:
        ray = ray_cast_limit(model, gain, directions=directions, seed=seed)
    cx = refuting_point(D, ray)
    eng = engine if engine is not None else InProcess()
    shared = Shared.of(D, _direct_problem, model, gain)
    cert, cx, boxes, tree, kinds, rlo, rhi = _METHODS[method](D, cx, rel_tol, max_boxes, progress, eng, shared)
    if cert <= 0.0:  # nothing certified (budget too small): no tree
        cert, tree, kinds = 0.0, [], []
    gap = (cx.q - cert) / cx.q
    res = DirectResult(model=model.name, gain=gain.name, certified_level=cert, refuted_level=cx.q, counterexample=cx,
                       ray_cast=ray, rel_gap=gap, converged=cert >= cx.q * (1.0 - rel_tol), method=method, boxes=boxes, tree=tuple(tree),
                       leaf_kinds=tuple(kinds), root_lower=rlo, root_upper=rhi, rel_tol=rel_tol,
                       seconds=time.perf_counter() - t0)
    logger.info("direct level (%s): certified %.10g, refuted %.10g, ray cast %.10g, gap %.2e, %d boxes, %.2f s",
                method, cert, cx.q, ray.limit, gap, boxes, res.seconds)
    return res


def _run_best_first(D: DirectProblem, cx: Counterexample, rel_tol: float, max_boxes: int,
                    progress: Callable[[float], None] | None, engine: Engine, shared: Shared[DirectProblem],
                    ) -> tuple[float, Counterexample, int, list[int], list[str], np.ndarray, np.ndarray]:
    cert, cx, boxes, nodes, rlo, rhi = _best_first(D, cx, rel_tol, max_boxes, progress, engine, shared)
    tree, kinds = _serialise(nodes)
    return cert, cx, boxes, tree, kinds, rlo, rhi


def _run_bisection(D: DirectProblem, cx: Counterexample, rel_tol: float, max_boxes: int,
                   progress: Callable[[float], None] | None, engine: Engine, shared: Shared[DirectProblem],
                   ) -> tuple[float, Counterexample, int, list[int], list[str], np.ndarray, np.ndarray]:
    lo, hi = 0.0, cx.q
    best: DirectCheck | None = None
    boxes = 0
    while (hi - lo) > rel_tol * cx.q:
        mid = 0.5 * (lo + hi)
        chk = branch_and_bound(D, mid, max_boxes)
        boxes += chk.boxes
        if chk.verdict is Verdict.VERIFIED:
            lo, best = mid, chk
        else:
            hi = mid
            if chk.counterexample is not None and chk.counterexample.q < cx.q:
                cx = chk.counterexample
        if progress is not None:
            progress(min(1.0, rel_tol * cx.q / max(hi - lo, 1e-300)))
    if best is None:
        rlo, rhi = D.root_box(cx.q)
        return 0.0, cx, boxes, [], [], rlo, rhi
    return best.level, cx, boxes, list(best.tree), list(best.leaf_kinds), best.root_lower, best.root_upper


_METHODS: dict[str, Callable[..., tuple[float, Counterexample, int, list[int], list[str], np.ndarray, np.ndarray]]] = {
    "best_first": _run_depth_first,
    "bisection": _run_bisection,
}
