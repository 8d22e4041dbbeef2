r"""The fixed-level branch and bound: certify or refute :math:`E(P, c) \subseteq
\{z : |\phi_u(z, Kz)| \le \bar u\}` (:func:`certify_direct`).

Boxes in z (all n flat coordinates: ``v = Kz`` involves every one) are bisected at their midpoints
along one coordinate per split (:func:`split_dimension`), depth first, from the root box of
:meth:`~verify.direct.enclosure.DirectProblem.root_box`. A box is closed as ``outside`` when the
tangent-plane bound of :math:`z'Pz` over it exceeds c, as ``inside`` when the enclosure of phi_u
lies within :math:`[-\bar u, \bar u]` and the trusted kernel's rule accepts the box
(:meth:`~verify.direct.enclosure.DirectProblem.inside_leaf`); otherwise it is probed (midpoint, :math:`z_0`, the midpoint
scaled onto the boundary) for a counterexample and split. The result is the pre-order tree of
:mod:`verify.direct.tree`.
"""

from __future__ import annotations

import logging
import math
import time
from fractions import Fraction
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg
from flint import arb

from verify.direct.enclosure import DirectProblem, check_level
from verify.direct.results import Counterexample, DirectCheck
from verify.errors import InputError, Verdict
from verify.numeric import tolerances as tol
from verify.numeric.defaults import DIRECT_MAX_BOXES  # re-exported: the one definition

if TYPE_CHECKING:  # pragma: no cover
    from verify.gains import Gain
    from verify.model import FlatModel

__all__ = ["BOUNDARY_PROBES", "DIRECT_MAX_BOXES", "boundary_probe", "branch_and_bound", "certify_direct",
           "on_boundary", "split_dimension"]

logger = logging.getLogger(__name__)




#: Random points just inside the boundary of E(P, c) tried as counterexamples before a fixed-level
#: branch and bound (a too-large level is violated in a thin sliver at the boundary).
BOUNDARY_PROBES = 4096


def split_dimension(lo: np.ndarray, hi: np.ndarray, root_w: np.ndarray, mags: np.ndarray | None,
                    P: np.ndarray, u_bar: float, level: float, depth: np.ndarray, *,
                    max_depth: int = tol.DIRECT_MAX_DEPTH) -> int:
    """Split where the box's widths matter most: the enclosure's derivative terms |D_i| w_i (relative
    to u_bar) plus the quadratic form's |dq/dz_i| w_i (relative to the level); the widest side
    relative to the root when no derivative enclosure is available. Coordinates at the depth cap are
    skipped (returns -1 when all are): ``max_depth`` splits per coordinate."""
    w = hi - lo
    if mags is not None and np.all(np.isfinite(mags)):
        m = 0.5 * (lo + hi)
        gq = np.abs(2.0 * (P @ m)) + np.abs(P) @ w
        score = w * (mags / u_bar + gq / max(level, 1e-300))
    else:
        score = w / root_w
    score = np.where(depth < max_depth, score, -1.0)
    k = int(np.argmax(score))
    return k if score[k] >= 0 else -1


def certify_direct(
    model: FlatModel,
    gain: Gain,
    level: float,
    *,
    max_boxes: int = DIRECT_MAX_BOXES,
    probes: int = BOUNDARY_PROBES,
    seed: int = 0,
) -> DirectCheck:
    """Certify or refute E(P, level) ⊆ {z : |phi_u(z, Kz)| <= u_bar} by depth-first branch and bound.

    A quick counterexample search comes first: ``probes`` random points just inside the boundary
    of E(P, level) (where a violation of a slightly too large level lives) are evaluated in floats
    and the violating ones re-evaluated rigorously. Then the branch and bound (module docstring),
    which also probes each box it cannot close at its midpoint, at the closest point to the origin
    and at the midpoint scaled onto the boundary of E(P, level). A box at the depth cap is left
    open and the search goes on (to look for a counterexample elsewhere).

    Parameters
    ----------
    model, gain
        The flat model and the gain (``K``, exact ``P``).
    level
        The level c (a double, taken exactly).
    max_boxes
        Box budget; running out is INCONCLUSIVE.
    probes, seed
        Number of boundary probes (0 for none) and their seed.

    Returns
    -------
    DirectCheck
        VERIFIED with the pre-order tree, REFUTED with a counterexample (re-evaluated at high
        precision), or INCONCLUSIVE.
    """
    c = check_level(level)
    if not (isinstance(max_boxes, int) and max_boxes >= 1):
        raise InputError(f"max_boxes: expected an integer >= 1, found {max_boxes!r}")
    if not (isinstance(probes, int) and probes >= 0):
        raise InputError(f"probes: expected an integer >= 0, found {probes!r}")
    return branch_and_bound(DirectProblem(model, gain), c, max_boxes, probes=probes, seed=seed)


def boundary_probe(D: DirectProblem, c: float, probes: int, seed: int) -> Counterexample | None:
    """A proven counterexample among random points just inside the boundary of E(P, c), if any."""
    if probes <= 0:
        return None
    rng = np.random.default_rng(seed)
    S = rng.normal(size=(probes, D.n))
    S *= (math.sqrt(c) * (1.0 - 2.0**-40)) / np.linalg.norm(S, axis=1)[:, None]
    Z = scipy.linalg.solve_triangular(D.cholesky, S.T, trans="T", lower=True).T
    with np.errstate(all="ignore"):
        u = np.abs(D.phi_float(Z))
    bad = np.flatnonzero(~(u <= D.u_bar))
    order = bad[np.argsort(-np.nan_to_num(u[bad], nan=np.inf))]
    c_q = Fraction(c)
    for k in order[:32]:
        if D.q_exact(Z[k]) <= c_q:
            cx = D.counterexample(Z[k])
            if cx is not None:
                return cx
    return None


def on_boundary(D: DirectProblem, m: np.ndarray, c: float) -> np.ndarray | None:
    """The point m scaled (towards the origin when outside) onto just inside the boundary of E(P, c)."""
    q = float(m @ D.P @ m)
    if not q > 0:
        return None
    return m * (math.sqrt(c / q) * (1.0 - 2.0**-40))


def branch_and_bound(D: DirectProblem, c: float, max_boxes: int, *, probes: int = 0, seed: int = 0) -> DirectCheck:
    """The depth-first branch and bound of :func:`certify_direct` at level ``c`` on a prepared
    problem (arguments already checked); also one step of the bisection search.

    Returns
    -------
    DirectCheck
        VERIFIED with the pre-order tree, REFUTED with a counterexample, or INCONCLUSIVE.
    """
    t0 = time.perf_counter()
    rlo, rhi = D.root_box(c)
    root_w = rhi - rlo
    c_arb = arb(c)
    c_q = Fraction(c)
    stack: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = [(rlo, rhi, np.zeros(D.n, dtype=int))]
    tree: list[int] = []
    kinds: list[str] = []
    boxes = 0
    stuck = 0

    def done(verdict: Verdict, reason: str, cx: Counterexample | None = None) -> DirectCheck:
        ok = verdict is Verdict.VERIFIED
        logger.debug("direct level %.10g: %s (%d boxes): %s", c, verdict.value, boxes, reason)
        return DirectCheck(level=c, verdict=verdict, boxes=boxes, tree=tuple(tree) if ok else (),
                           leaf_kinds=tuple(kinds) if ok else (), root_lower=rlo, root_upper=rhi,
                           counterexample=cx, reason=reason, seconds=time.perf_counter() - t0)

    cx0 = boundary_probe(D, c, probes, seed)
    if cx0 is not None:
        return done(Verdict.REFUTED, f"boundary probe: counterexample at z'Pz = {cx0.q:.10g} <= level", cx0)
    while stack:
        lo, hi, depth = stack.pop()
        if boxes >= max_boxes:
            return done(Verdict.INCONCLUSIVE, f"box budget of {max_boxes} exhausted")
        boxes += 1
        L, z0 = D.qmin(lo, hi)
        if L > c_arb:
            tree.append(-1)
            kinds.append("outside")
            continue
        inside, pm, mags = D.inside_leaf(lo, hi)  # the kernel's own rule closes it (DirectProblem.inside_leaf)
        if inside:
            tree.append(-1)
            kinds.append("inside")
            continue
        mid = 0.5 * (lo + hi)
        for p, pre in ((mid, pm), (z0, None), (on_boundary(D, mid, c), None)):
            if p is None or (pre is not None and not D.outside(pre)):
                continue
            if pre is None and not D.violated_float(p[None, :])[0]:
                continue
            if D.q_exact(p) <= c_q:
                cx = D.counterexample(p)
                if cx is not None:
                    return done(Verdict.REFUTED, f"counterexample at z'Pz = {cx.q:.10g} <= level", cx)
        k = split_dimension(lo, hi, root_w, mags, D.P, D.u_bar, c, depth, max_depth=D.max_depth)
        if k < 0:
            stuck += 1  # left open: the verdict can no longer be VERIFIED; look on for a counterexample
            continue
        tree.append(k)
        m = mid[k]
        d2 = depth.copy()
        d2[k] += 1
        hi_l = hi.copy()
        hi_l[k] = m
        lo_r = lo.copy()
        lo_r[k] = m
        stack.append((lo_r, hi, d2))
        stack.append((lo, hi_l, d2))  # left child next: pre-order
    if stuck:
        return done(Verdict.INCONCLUSIVE, f"{stuck} boxes meet the ellipsoid, cannot be closed and are at the depth cap")
    return done(Verdict.VERIFIED, f"tree closed with {len(kinds)} leaves")
