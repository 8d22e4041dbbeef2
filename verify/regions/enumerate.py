"""Exact enumeration of the full-dimensional activation regions of a ReLU network inside a box.

See the package docstring (:mod:`verify.regions`) for the algorithm and its measured cost.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from verify.numeric import tolerances
from verify.errors import DimensionError, InputError
from verify.network.core import ReluNetwork
from verify.regions import cells
from verify.regions.cells import Cell
from verify.solvers.lp import chebyshev_ball
from verify.regions.polytope import Polytope, Region

logger = logging.getLogger(__name__)

#: ``progress(layer, cells_done, cells_total)``, called after each cell of a layer is subdivided.
ProgressCallback = Callable[[int, int, int], None]


@dataclass
class Leaf:
    """A full-dimensional cell with its activation pattern and affine piece (internal)."""

    cell: Cell
    pattern: tuple[bool, ...]
    c: np.ndarray
    c0: float
    interior: np.ndarray


def check_box(n: int, lower: Sequence[float] | np.ndarray, upper: Sequence[float] | np.ndarray,
              *, what: str = "box") -> tuple[np.ndarray, np.ndarray]:
    """Validate a box over ``n`` coordinates; raise :class:`DimensionError` / :class:`InputError`."""
    lo = np.asarray(lower, dtype=float)
    hi = np.asarray(upper, dtype=float)
    for name, a in (("lower", lo), ("upper", hi)):
        if a.shape != (n,):
            found = "x".join(map(str, a.shape)) or "scalar"
            raise DimensionError(f"{what}.{name}: expected {n} entries (one per network input), found {found}")
        if not np.all(np.isfinite(a)):
            raise InputError(f"{what}.{name}: expected finite numbers, found {a.tolist()}")
    if np.any(lo > hi):
        i = int(np.flatnonzero(lo > hi)[0])
        raise InputError(f"{what}: lower[{i}] = {lo[i]} exceeds upper[{i}] = {hi[i]}")
    return lo, hi


def composed_layer(
    W: np.ndarray, b: np.ndarray, M: np.ndarray, m: np.ndarray, *, zero_tol: float
) -> tuple[np.ndarray, np.ndarray]:
    """Pre-activations ``W (M x + m) + b = H x + beta`` of a layer on a cell, with cancellation
    residues (``|value| <= zero_tol * sum of |products|``) set to exactly zero."""
    H = W @ M
    beta = W @ m + b
    if zero_tol > 0:
        H[np.abs(H) <= zero_tol * (np.abs(W) @ np.abs(M))] = 0.0
        beta[np.abs(beta) <= zero_tol * (np.abs(W) @ np.abs(m) + np.abs(b))] = 0.0
    return H, beta


def split_arrangement(
    cell: Cell, H: np.ndarray, beta: np.ndarray, codes: np.ndarray, *, vertex_tol: float, scale: float
) -> list[tuple[Cell, np.ndarray]]:
    """All cells of the arrangement ``{H_j x + beta_j = 0}`` inside ``cell``, each with its sign vector
    (True where ``H_j x + beta_j > 0`` in the interior; a hyperplane vanishing identically counts
    as False). Depth-first: a hyperplane that does not cross a cell is decided for all its
    descendants and never evaluated again."""
    norms = np.linalg.norm(H, axis=1)
    eps_all = vertex_tol * norms * scale
    out: list[tuple[Cell, np.ndarray]] = []
    stack: list[tuple[Cell, np.ndarray, np.ndarray]] = [(cell, np.arange(len(H)), np.zeros(len(H), dtype=bool))]
    while stack:
        c, rem, sg = stack.pop()
        if rem.size == 0:
            out.append((c, sg))
            continue
        S = c.V @ H[rem].T + beta[rem]
        eps = eps_all[rem]
        negany = (S < -eps).any(axis=0)
        posany = (S > eps).any(axis=0)
        cross = negany & posany
        sg = sg.copy()
        nc = ~cross
        sg[rem[nc]] = posany[nc]
        if not cross.any():
            out.append((c, sg))
            continue
        jj = np.flatnonzero(cross)
        j = int(jj[0])
        k = int(rem[j])
        rest = rem[jj[1:]]
        neg, pos = cells.split(c, H[k], float(beta[k]), S[:, j], float(eps[j]), int(codes[k]))
        sn = sg.copy()
        sn[k] = False
        sp = sg.copy()
        sp[k] = True
        stack.append((pos, rest, sp))
        stack.append((neg, rest, sn))
    return out


def full_dim_point(cell: Cell, *, min_radius: float) -> np.ndarray | None:
    """A point at distance at least ``min_radius`` from every row of ``cell``, or ``None`` when the
    Chebyshev radius is below ``min_radius``. The vertex centroid is tried first (no LP)."""
    x = cell.V.mean(axis=0)
    if cells.inner_radius(cell, x) >= min_radius:
        return x
    ball = chebyshev_ball(cell.A, cell.b)  # raises SolverError unless optimal or infeasible
    if ball.center is not None and ball.radius >= min_radius:
        return ball.center
    return None


def enumerate_cells(
    weights: Sequence[np.ndarray],
    biases: Sequence[np.ndarray],
    cell0: Cell,
    *,
    scale: float,
    min_radius: float,
    vertex_tol: float,
    zero_tol: float,
    progress: ProgressCallback | None = None,
) -> list[Leaf]:
    """Layer-by-layer subdivision of ``cell0`` by the hidden layers (internal driver)."""
    d = cell0.dim
    x0 = full_dim_point(cell0, min_radius=min_radius)
    if x0 is None:
        return []
    items: list[tuple[Cell, tuple[bool, ...], np.ndarray, np.ndarray, np.ndarray]] = [
        (cell0, (), np.eye(d), np.zeros(d), x0)
    ]
    offset = 0
    for k, (W, b) in enumerate(zip(weights[:-1], biases[:-1])):
        W = np.asarray(W, dtype=float)
        b = np.asarray(b, dtype=float)
        codes = offset + np.arange(W.shape[0])
        nxt = []
        for i, (cell, pat, M, m, _) in enumerate(items):
            H, beta = composed_layer(W, b, M, m, zero_tol=zero_tol)
            for child, sg in split_arrangement(cell, H, beta, codes, vertex_tol=vertex_tol, scale=scale):
                x = full_dim_point(child, min_radius=min_radius)
                if x is None:
                    logger.debug("dropped a sliver cell (Chebyshev radius < %g)", min_radius)
                    continue
                f = sg.astype(float)
                nxt.append((child, pat + tuple(bool(s) for s in sg), f[:, None] * H, f * beta, x))
            if progress is not None:
                progress(k, i + 1, len(items))
        logger.debug("layer %d: %d cells", k, len(nxt))
        items = nxt
        offset += W.shape[0]
    WL = np.asarray(weights[-1], dtype=float)
    bL = np.asarray(biases[-1], dtype=float)
    leaves = []
    for cell, pat, M, m, x in items:
        c, c0 = composed_layer(WL, bL, M, m, zero_tol=zero_tol)
        leaves.append(Leaf(cell, pat, c[0], float(c0[0]), x))
    return leaves


def cell_polytope(cell: Cell, *, rank_tol: float = tolerances.REGION_FACET_RANK_TOL) -> Polytope:
    """The cell's facets (redundant and duplicate rows removed) as a :class:`Polytope`."""
    mask = cells.facet_mask(cell, rank_tol=rank_tol)
    return Polytope(
        cell.A[mask], cell.b[mask], tuple(cells.label_of(int(s)) for s in cell.src[mask]), cell.V
    )


def leaf_region(leaf: Leaf) -> Region:
    """The :class:`Region` of an enumeration leaf (its cell reduced to facets)."""
    return Region(leaf.pattern, cell_polytope(leaf.cell), leaf.c, leaf.c0, leaf.interior)


def enumerate_regions(
    net: ReluNetwork,
    lower: Sequence[float] | np.ndarray,
    upper: Sequence[float] | np.ndarray,
    *,
    min_radius: float = tolerances.REGION_MIN_RADIUS,
    vertex_tol: float = tolerances.VERTEX_TOL,
    zero_tol: float = tolerances.REGION_ZERO_COEF_TOL,
    progress: ProgressCallback | None = None,
) -> list[Region]:
    """The full-dimensional activation regions of ``net`` inside ``lower <= x <= upper``.

    Parameters
    ----------
    net
        The network; ``x`` is its input vector in the order of ``net.inputs``.
    lower, upper
        The box (``lower <= upper``; a box with an empty interior has no regions).
    min_radius
        A region counts when it contains a ball of this radius (``REGION_MIN_RADIUS``).
    vertex_tol
        A vertex closer than ``vertex_tol * max(1, max|box|)`` to a hyperplane lies on it.
    zero_tol
        Relative cancellation threshold for composed pre-activation coefficients
        (``REGION_ZERO_COEF_TOL``); an identically zero pre-activation is inactive.
    progress
        Optional ``progress(layer, cells_done, cells_total)``.

    Returns
    -------
    list of Region
        Exactly one region per activation pattern whose cell has a non-empty interior
        (with the identically-zero convention), in depth-first order.

    Raises
    ------
    DimensionError
        ``lower``/``upper`` do not have one entry per network input.
    InputError
        Non-finite bounds or ``lower > upper``.
    """
    lo, hi = check_box(net.n_inputs, lower, upper)
    check_options(min_radius=min_radius, vertex_tol=vertex_tol, zero_tol=zero_tol)
    if np.any(hi - lo <= 0):
        logger.info("the box has an empty interior: no full-dimensional regions")
        return []
    scale = max(1.0, float(np.max(np.abs(np.concatenate([lo, hi])))))
    leaves = enumerate_cells(
        net.weights, net.biases, cells.box_cell(lo, hi),
        scale=scale, min_radius=min_radius, vertex_tol=vertex_tol, zero_tol=zero_tol, progress=progress,
    )
    return [leaf_region(leaf) for leaf in leaves]


def check_options(**opts: float) -> None:
    """Raise :class:`InputError` unless every keyword value is a finite number ``>= 0``.

    Parameters
    ----------
    **opts
        Option names and values (tolerances, radii).
    """
    for name, val in opts.items():
        if not (isinstance(val, (int, float)) and np.isfinite(val) and val >= 0):
            raise InputError(f"{name}: expected a finite non-negative number, found {val!r}")
