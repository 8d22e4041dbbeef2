r"""LP tightening of pre-activation bounds, with safe (dual-derived) bounds and a small split B&B.

:func:`lp_tightened_bounds`: for layers 2, 3, ... and the output, minimise and maximise each
pre-activation over the LP relaxation of the big-M encoding of all previous layers (whose
projection is the triangle relaxation; an LP per bound, solved by
:class:`verify.solvers.lp.HighsLP`). The bound kept is not the LP's primal value but a bound
re-derived from the LP's duals by weak duality with rounding-error control (:func:`safe_lp_bound`,
after Neumaier and Shcherbina 2004), minus ``pad``; any dual vector gives a valid bound, so a
solver tolerance cannot make it unsound. An LP that is not solved to optimality keeps the previous
bound. With ``split_budget > 1`` each bound is improved by a small best-first LP branch-and-bound
over earlier neurons' phases (:func:`split_bound`: every leaf bounded the same safe way; a leaf is
dropped as infeasible only with a checked Farkas ray, :func:`infeasible_proven`).

Stable neurons (``lower >= stable_tol``: always active; ``upper <= -stable_tol``: always inactive)
need no binary in the MILP. The LP solver is :class:`verify.solvers.lp.HighsLP` unless another
``lp_factory`` is given.
"""

from __future__ import annotations

import heapq
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike

from verify.bounds.interval import TINY, gamma, interval_bounds, propagate
from verify.bounds.types import NeuronBounds, check_box
from verify.errors import InputError
from verify.network.core import ReluNetwork
from verify.numeric import tolerances as tol
from verify.solvers.lp import HighsLP
from verify.solvers.options import check_limit, check_nonneg

logger = logging.getLogger(__name__)

__all__ = [
    "BigMRelaxation",
    "LPFactory",
    "bigm_relaxation",
    "infeasible_proven",
    "lp_tightened_bounds",
    "safe_lp_bound",
    "split_bound",
]


def safe_lp_bound(
    cost: np.ndarray,
    A: np.ndarray | sp.spmatrix | sp.sparray,
    row_lower: np.ndarray,
    row_upper: np.ndarray,
    col_lower: np.ndarray,
    col_upper: np.ndarray,
    row_dual: np.ndarray,
    *,
    offset: float = 0.0,
) -> float:
    r"""A rigorous lower bound of ``min c'x + offset`` over ``{r_l <= A x <= r_u, x_l <= x <= x_u}``
    from ANY row multipliers ``y`` (weak duality; Neumaier and Shcherbina 2004).

    For every feasible ``x``,

    .. math::
        c^\top x = (c - A^\top y)^\top x + y^\top (A x)
        \ge \sum_j \min(r_j x^l_j, r_j x^u_j) + \sum_i \min(y_i r^l_i, y_i r^u_i),
        \quad r = c - A^\top y,

    which needs finite column bounds (and, for each ``y_i``, the row bound on its side; a
    multiplier pointing at an infinite row bound is set to 0). The floating-point error of every
    step is bounded with ``gamma_n`` and subtracted. With the optimal duals the bound is the LP
    optimum up to rounding; with poor duals it is merely loose, never invalid.

    Parameters
    ----------
    cost, A, row_lower, row_upper, col_lower, col_upper
        The LP (``A`` dense or sparse, ``m x n``).
    row_dual
        Multipliers ``y`` (HiGHS ``row_dual`` of the minimisation).
    offset
        Constant added to the objective.

    Returns
    -------
    float
        A lower bound; ``-inf`` if a column bound needed is infinite.
    """
    A = sp.csr_matrix(A, dtype=float)
    c = np.asarray(cost, dtype=float)
    y = np.asarray(row_dual, dtype=float).copy()
    rl, ru = np.asarray(row_lower, dtype=float), np.asarray(row_upper, dtype=float)
    xl, xu = np.asarray(col_lower, dtype=float), np.asarray(col_upper, dtype=float)
    y[~np.isfinite(y)] = 0.0
    y[(y > 0) & ~np.isfinite(rl)] = 0.0
    y[(y < 0) & ~np.isfinite(ru)] = 0.0
    AT = A.T.tocsr()
    r = c - AT @ y
    nnz_col = int(np.diff(AT.indptr).max()) if AT.shape[0] and AT.nnz else 0
    r_err = gamma(nnz_col + 1) * (np.abs(c) + abs(AT) @ np.abs(y)) + (nnz_col + 2) * TINY
    # column terms: min over [xl, xu] of r_j x_j, with r_j known to +- r_err
    need_l = r > 0
    need_u = r < 0
    if np.any((need_l | (r_err > 0)) & ~np.isfinite(xl)) or np.any((need_u | (r_err > 0)) & ~np.isfinite(xu)):
        return -math.inf
    col_term = np.where(need_l, r * xl, np.where(need_u, r * xu, 0.0))
    col_term = col_term - r_err * np.maximum(np.abs(xl), np.abs(xu))
    row_term = np.where(y > 0, y * np.where(np.isfinite(rl), rl, 0.0), np.where(y < 0, y * np.where(np.isfinite(ru), ru, 0.0), 0.0))
    terms = np.concatenate([col_term, row_term, [offset]])
    total = float(np.sum(terms))
    err = gamma(terms.size + 2) * float(np.sum(np.abs(terms))) + (terms.size + 2) * TINY
    # the products r*xl and y*rl are each rounded once (relative u): covered by gamma of the sum
    return float(np.nextafter(total - err, -np.inf))


@dataclass
class BigMRelaxation:
    r"""LP data of the big-M encoding of hidden layers ``0..n_layers-1`` with :math:`\delta \in [0, 1]`.

    Columns: ``x``; per layer ``\hat z`` (every neuron), and ``z``, ``\delta`` (unstable neurons).
    For one neuron with :math:`l < 0 < u`, the projection of the big-M LP onto
    :math:`(\hat z, z)` is the triangle :math:`z \ge 0, z \ge \hat z, z \le u (\hat z - l)/(u - l)`,
    so the LP is exactly the triangle relaxation; its advantage is that fixing the column
    :math:`\delta_j` to 0 or 1 splits on the neuron's phase (exactly, with no new rows).

    Attributes
    ----------
    A, row_lower, row_upper, col_lower, col_upper
        The LP.
    h_cols
        Column of each input of the next layer, -1 for a constant 0.
    zhat_cols
        Per relaxed layer, the column of each pre-activation.
    z_cols, zhat_of_z, delta_cols
        For all unstable neurons: the columns of ``z``, of the matching ``zhat`` and of ``delta``.
    """

    A: sp.csc_matrix
    row_lower: np.ndarray
    row_upper: np.ndarray
    col_lower: np.ndarray
    col_upper: np.ndarray
    h_cols: np.ndarray  # column of each input of the next layer, -1 for a constant 0
    zhat_cols: list[np.ndarray]  # per relaxed layer, the column of each pre-activation
    z_cols: np.ndarray  # all unstable neurons: column of z
    zhat_of_z: np.ndarray  # ... of the matching zhat
    delta_cols: np.ndarray  # ... of delta


def bigm_relaxation(net: ReluNetwork, b: NeuronBounds, n_layers: int) -> BigMRelaxation:
    r"""Rows: :math:`\hat z_k - W_k h_{k-1} = b_k`; for an unstable neuron
    :math:`z - \hat z \ge 0`, :math:`z - \hat z - l \delta \le -l`, :math:`z - u \delta \le 0`;
    column bounds :math:`x \in` box, :math:`\hat z \in [l, u]`, :math:`z \in [0, \max(u, 0)]`,
    :math:`\delta \in [0, 1]`. Stable active neurons pass :math:`\hat z` on, stable inactive
    neurons pass nothing (0). All data are the exact doubles of the network and the bounds.

    Parameters
    ----------
    net
        The network.
    b
        Valid bounds of its neurons over the box.
    n_layers
        Relax hidden layers ``0..n_layers-1``.

    Returns
    -------
    BigMRelaxation
    """
    d = net.n_inputs
    rows: list[int] = []
    cols: list[int] = []
    vals: list[float] = []
    rl: list[float] = []
    ru: list[float] = []
    cl: list[float] = list(b.input_lower)
    cu: list[float] = list(b.input_upper)
    h_cols = np.arange(d)
    zhat_cols: list[np.ndarray] = []
    z_cols: list[int] = []
    zhat_of_z: list[int] = []
    delta_cols: list[int] = []
    n_col = d
    n_row = 0

    def row(entries: list[tuple[int, float]], lo: float, hi: float) -> None:
        nonlocal n_row
        for c, v in entries:
            rows.append(n_row)
            cols.append(c)
            vals.append(v)
        rl.append(lo)
        ru.append(hi)
        n_row += 1

    for k in range(n_layers):
        W, bias = net.weights[k], net.biases[k]
        lo, hi = b.lower[k], b.upper[k]
        act, off = b.stable_active[k], b.stable_inactive[k]
        n = W.shape[0]
        zhat = np.arange(n_col, n_col + n)
        zhat_cols.append(zhat)
        n_col += n
        cl.extend(lo)
        cu.extend(hi)
        for j in range(n):
            ent = [(int(zhat[j]), 1.0)]
            ent += [(int(h_cols[i]), -float(W[j, i])) for i in np.nonzero(W[j])[0] if h_cols[i] >= 0]
            row(ent, float(bias[j]), float(bias[j]))
        new_h = np.full(n, -1)
        for j in range(n):
            if off[j]:
                continue
            if act[j]:
                new_h[j] = zhat[j]
                continue
            lj, uj = float(lo[j]), float(hi[j])
            zc, dc = n_col, n_col + 1
            n_col += 2
            cl += [0.0, 0.0]
            cu += [max(uj, 0.0), 1.0]
            new_h[j] = zc
            z_cols.append(zc)
            zhat_of_z.append(int(zhat[j]))
            delta_cols.append(dc)
            row([(zc, 1.0), (int(zhat[j]), -1.0)], 0.0, math.inf)
            row([(zc, 1.0), (int(zhat[j]), -1.0), (dc, -lj)], -math.inf, -lj)
            row([(zc, 1.0), (dc, -uj)], -math.inf, 0.0)
        h_cols = new_h
    A = sp.csc_matrix((vals, (rows, cols)), shape=(n_row, n_col))
    return BigMRelaxation(
        A, np.array(rl), np.array(ru), np.array(cl), np.array(cu), h_cols, zhat_cols,
        np.array(z_cols, dtype=int), np.array(zhat_of_z, dtype=int), np.array(delta_cols, dtype=int),
    )


#: ``factory(A, row_lower, row_upper, col_lower, col_upper, time_limit=..., feasibility_tol=...)``,
#: an LP loaded once and solved for many costs: :class:`verify.solvers.lp.HighsLP` (the default).
LPFactory = Callable[..., HighsLP]


def infeasible_proven(rel: BigMRelaxation, cl: np.ndarray, cu: np.ndarray, ray: np.ndarray | None) -> bool:
    """True only if ``ray`` (either sign) is a Farkas certificate, checked with rounding control:
    a lower bound > 0 of ``min 0'x`` over the LP.

    Parameters
    ----------
    rel
        The LP's rows.
    cl, cu
        The column bounds of the leaf.
    ray
        HiGHS's dual ray (``None`` if it gave none).

    Returns
    -------
    bool
    """
    if ray is None or ray.shape != rel.row_lower.shape:
        return False
    zero = np.zeros(rel.A.shape[1])
    for y in (ray, -ray):
        if safe_lp_bound(zero, rel.A, rel.row_lower, rel.row_upper, cl, cu, y) > 0.0:
            return True
    return False


def split_bound(
    lp: HighsLP,
    rel: BigMRelaxation,
    cost: np.ndarray,
    offset: float,
    sense: Literal["min", "max"],
    budget: int,
) -> float | None:
    """A safe lower ('min') / upper ('max') bound of ``cost'x + offset`` over the big-M LP, improved
    by a best-first LP branch-and-bound on the ``delta`` columns with at most ``budget`` LPs.

    Every leaf bound comes from :func:`safe_lp_bound` with that leaf's column bounds (a leaf
    whose LP fails inherits its parent's duals, still valid; a leaf is pruned as infeasible only
    with a checked Farkas ray). The leaves partition the binaries' values, so the worst leaf
    bound is valid for the MILP, hence for the network.

    Parameters
    ----------
    lp
        The LP solver loaded with ``rel``.
    rel
        The big-M relaxation.
    cost, offset
        The objective ``cost'x + offset``.
    sense
        ``'min'`` (a lower bound) or ``'max'`` (an upper bound).
    budget
        At most this many LPs.

    Returns
    -------
    float or None
        The bound, or ``None`` if the root LP fails (the caller keeps its previous bound).
    """
    c = cost if sense == "min" else -cost
    off = offset if sense == "min" else -offset

    def leaf(cl: np.ndarray, cu: np.ndarray, parent_dual: np.ndarray | None) -> tuple[float, np.ndarray | None, np.ndarray | None]:
        res = lp.solve(cost, sense=sense, col_lower=cl, col_upper=cu)
        status = getattr(res, "status", None)
        y = getattr(res, "row_dual", None)
        if status == "optimal" and y is not None:
            return safe_lp_bound(c, rel.A, rel.row_lower, rel.row_upper, cl, cu, y, offset=off), res.x, y
        if status == "infeasible" and infeasible_proven(rel, cl, cu, getattr(res, "farkas", None)):
            return math.inf, None, None
        if parent_dual is not None:
            return safe_lp_bound(c, rel.A, rel.row_lower, rel.row_upper, cl, cu, parent_dual, offset=off), None, None
        return -math.inf, None, None

    root_b, root_x, root_y = leaf(rel.col_lower, rel.col_upper, None)
    if root_x is None and not math.isinf(root_b):
        return None
    if not math.isfinite(root_b) and root_b < 0:
        return None
    # open leaves: (bound, tiebreak, col_lower, col_upper, x, duals)
    heap: list[tuple[float, int, np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]] = []
    counter = 0
    heapq.heappush(heap, (root_b, counter, rel.col_lower, rel.col_upper, root_x, root_y))
    used = 1
    while heap and used + 2 <= budget:
        bnd, _, cl, cu, x, y = heap[0]
        if not math.isfinite(bnd) or x is None or rel.delta_cols.size == 0:
            break
        free = cl[rel.delta_cols] < cu[rel.delta_cols]
        gap = np.where(free, x[rel.z_cols] - np.maximum(x[rel.zhat_of_z], 0.0), -1.0)
        i = int(np.argmax(gap))
        if gap[i] <= 1e-9:
            break  # the worst leaf's LP optimum is a true network point: branching cannot help
        heapq.heappop(heap)
        dc = rel.delta_cols[i]
        for v in (0.0, 1.0):
            ncl, ncu = cl.copy(), cu.copy()
            ncl[dc] = ncu[dc] = v
            # the phase fixes the sign of zhat and the range of z (valid tightening of the leaf)
            zc, zh = rel.z_cols[i], rel.zhat_of_z[i]
            if v == 0.0:
                ncu[zh] = min(ncu[zh], 0.0)
                ncu[zc] = 0.0
            else:
                ncl[zh] = max(ncl[zh], 0.0)
            if np.any(ncl > ncu):
                continue  # this phase is empty by the column bounds alone
            b2, x2, y2 = leaf(ncl, ncu, y)
            b2 = max(b2, bnd)  # a child's region lies inside its parent's
            used += 1
            counter += 1
            if b2 < math.inf:
                heapq.heappush(heap, (b2, counter, ncl, ncu, x2, y2))
    if not heap:
        return None  # every leaf infeasible: impossible over a non-empty box; keep the old bound
    worst = heap[0][0]
    if not math.isfinite(worst):
        return None
    return worst if sense == "min" else -worst


def lp_tightened_bounds(
    net: ReluNetwork,
    lower: ArrayLike,
    upper: ArrayLike,
    *,
    initial: NeuronBounds | None = None,
    pad: float = tol.BIGM_PAD,
    split_budget: int = 1,
    lp_time_limit: float | None = None,
    stable_tol: float = tol.STABLE_TOL,
    feasibility_tol: float = tol.LP_FEASIBILITY_TOL,
    lp_factory: LPFactory | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> NeuronBounds:
    r"""Bounds tightened by LP over the triangle relaxation of the previous layers.

    Layer by layer from the second hidden layer to the output: for each neuron whose bounds
    matter (stable inactive neurons are skipped), minimise and maximise its pre-activation over
    the LP relaxation of the big-M encoding of all previous layers (whose projection is the
    triangle relaxation), with the previous layers' bounds already tightened. Each bound is
    re-derived from the LP duals (:func:`safe_lp_bound`), widened by ``pad`` and intersected with
    the previous bound; after each layer the interval bounds of the later layers are recomputed
    from the tightened ones and intersected too.

    Parameters
    ----------
    net, lower, upper
        The network and the input box.
    initial
        Valid bounds for this box to start from (default: :func:`interval_bounds`).
    pad
        Outward padding of every LP bound (``tolerances.BIGM_PAD``; larger is safer).
    split_budget
        LPs per bound. 1: the plain LP relaxation. More: a best-first LP branch-and-bound that
        splits earlier neurons' phases (fixing :math:`\delta_j` to 0/1) where the relaxation is
        loosest, keeping the worst open leaf's bound (valid, tighter).
    lp_time_limit
        Seconds per LP (``None``: none). An LP that stops early keeps the previous bound.
    stable_tol
        Margin of the stability test.
    feasibility_tol
        LP feasibility tolerance (affects tightness only: the bound is re-derived from the duals).
    lp_factory
        ``lp_factory(A, row_lower, row_upper, col_lower, col_upper, time_limit=..., feasibility_tol=...)``
        returning an object with ``solve(cost, sense=..., col_lower=..., col_upper=...) -> result``
        (``status``, ``value``, ``x``, ``row_dual``); default :class:`verify.solvers.lp.HighsLP`.
        For tests and other solvers.
    progress
        Called as ``progress(done, total)`` after each neuron.

    Returns
    -------
    NeuronBounds
        With ``method='lp'``, enclosed by ``initial``. (MILP tightening of the neurons still
        unstable is :func:`verify.encoding.extremes.milp_tightened_bounds`.)
    """
    lo, hi = check_box(net, lower, upper)
    pad = check_nonneg("pad", pad)
    stable_tol = check_nonneg("stable_tol", stable_tol)
    feasibility_tol = check_nonneg("feasibility_tol", feasibility_tol)
    lp_time_limit = check_limit("lp_time_limit", lp_time_limit)
    if isinstance(split_budget, bool) or not isinstance(split_budget, int) or split_budget < 1:
        raise InputError(f"split_budget: expected a positive integer, found {split_budget!r}")
    if initial is None:
        initial = interval_bounds(net, lo, hi, stable_tol=stable_tol)
    else:
        if not isinstance(initial, NeuronBounds):
            raise InputError(f"initial: expected NeuronBounds, found {type(initial).__name__}")
        initial.check_network(net)
        if not (np.array_equal(initial.input_lower, lo) and np.array_equal(initial.input_upper, hi)):
            raise InputError("initial: bounds were computed for another box")
    factory: LPFactory = lp_factory if lp_factory is not None else HighsLP

    lowers = [np.array(a) for a in initial.lower]
    uppers = [np.array(a) for a in initial.upper]
    out_lo, out_hi = initial.output_lower, initial.output_upper
    L = len(net.weights)
    total = sum(net.hidden_sizes[1:]) + 1
    done = 0

    def current(method: str = "lp") -> NeuronBounds:
        return NeuronBounds(lo, hi, tuple(lowers), tuple(uppers), out_lo, out_hi, method, stable_tol)

    for k in range(1, L):
        b = current()
        rel = bigm_relaxation(net, b, k)
        lp = factory(
            rel.A, rel.row_lower, rel.row_upper, rel.col_lower, rel.col_upper,
            time_limit=lp_time_limit, feasibility_tol=feasibility_tol,
        )
        W, bias = net.weights[k], net.biases[k]
        last = k == L - 1
        new_lo = np.array([out_lo]) if last else lowers[k].copy()
        new_hi = np.array([out_hi]) if last else uppers[k].copy()
        skip = np.zeros(1, dtype=bool) if last else b.stable_inactive[k]
        for j in range(W.shape[0]):
            if not skip[j]:
                cost = np.zeros(rel.A.shape[1])
                for i in np.nonzero(rel.h_cols >= 0)[0]:
                    cost[rel.h_cols[i]] += W[j, i]
                lb = split_bound(lp, rel, cost, float(bias[j]), "min", split_budget)
                if lb is not None:
                    new_lo[j] = max(new_lo[j], float(np.nextafter(lb - pad, -np.inf)))
                ub = split_bound(lp, rel, cost, float(bias[j]), "max", split_budget)
                if ub is not None:
                    new_hi[j] = min(new_hi[j], float(np.nextafter(ub + pad, np.inf)))
                if new_lo[j] > new_hi[j]:  # pragma: no cover - only from unsound input bounds
                    raise InputError(f"initial: bounds of layer {k} neuron {j} are inconsistent")
            done += 1
            if progress is not None:
                progress(done, total)
        if last:
            out_lo, out_hi = float(new_lo[0]), float(new_hi[0])
        else:
            lowers[k], uppers[k] = new_lo, new_hi
            out_lo, out_hi = propagate(net, lo, hi, lowers, uppers, k + 1, within=(out_lo, out_hi))
        logger.debug("layer %d tightened by LP", k)

    return current()


