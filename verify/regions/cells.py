"""Bounded polytopes kept in both representations, split by hyperplanes with the double-description update.

A :class:`Cell` holds the H-representation ``A x <= b`` (every row a candidate facet, each with an
integer source code), the vertices ``V`` and the incidence matrix ``Z`` (``Z[v, i]`` is true when
row ``i`` is tight at vertex ``v``). The incidence is maintained combinatorially, never recomputed
from coordinates, so the face lattice stays consistent under round-off.

Splitting by a hyperplane ``h(x) = w x + beta`` (see :func:`split`):

* ``s = V w + beta``; a vertex is negative, zero or positive with the tolerance
  ``eps = vertex_tol * ||w|| * scale`` (a distance). No negative vertex or no positive one: no split.
* Edges ``(u, v)`` with ``u`` negative and ``v`` positive are found with the combinatorial test:
  the smallest face containing both is ``F = {x in P : A_I x = b_I}``, ``I = Z(u) & Z(v)``, whose
  vertices are exactly those ``w`` with ``I <= Z(w)``; ``(u, v)`` is an edge iff ``F`` has no
  other vertex. This is exact under degeneracy (many rows tight at a vertex) and needs no rank test.
* Each crossing edge gives a new vertex ``u + t (v - u)``, ``t = s_u / (s_u - s_v)``, tight at
  ``I`` and at the new row. The children keep their side's vertices, the zero vertices and the new
  ones, and the new row (``w x <= -beta`` or ``-w x <= beta``).
* Rows tight at fewer than ``d`` vertices cannot be facets and are dropped (the face lattice of a
  polytope is determined by its facets, so the adjacency test stays exact).

Cost per split: ``O(|V| d)`` for the signs and ``O(|V_-| |V_+| |V| m)`` bit operations for the
edges, with no LP.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from verify.numeric import tolerances

# Source codes of rows: >= 0 is a hidden neuron (global index, layer by layer).
OUT_UPPER = -1_000_001  # network output <= bound
OUT_LOWER = -1_000_002  # network output >= -bound
BBOX_BASE = -2_000_000  # faces of an auxiliary bounding box (never facets of a result)
ROW_BASE = -3_000_000  # rows of a user-built polytope without labels ("row:<k>")


def lower_code(i: int) -> int:
    """The source code of the row ``x_i >= lower_i`` of the input box."""
    return -1 - 2 * i


def upper_code(i: int) -> int:
    """The source code of the row ``x_i <= upper_i`` of the input box."""
    return -2 - 2 * i


def label_of(code: int) -> str:
    """The public label of a row source code."""
    if code >= 0:
        return f"neuron:{code}"
    if code == OUT_UPPER:
        return "output:upper"
    if code == OUT_LOWER:
        return "output:lower"
    if code <= ROW_BASE:
        return f"row:{ROW_BASE - code}"
    if code <= BBOX_BASE:
        return f"bbox:{BBOX_BASE - code}"
    k = -1 - code
    return f"{'lower' if k % 2 == 0 else 'upper'}:{k // 2}"


@dataclass
class Cell:
    """A bounded full-dimensional polytope in H- and V-representation (mutable, internal)."""

    A: np.ndarray  # (m, d)
    b: np.ndarray  # (m,)
    src: np.ndarray  # (m,) int64 source codes
    V: np.ndarray  # (nv, d)
    Z: np.ndarray  # (nv, m) bool

    @property
    def dim(self) -> int:
        """The ambient dimension."""
        return int(self.V.shape[1])


def box_cell(lower: np.ndarray, upper: np.ndarray, *, codes: tuple[list[int], list[int]] | None = None) -> Cell:
    """The box ``lower <= x <= upper`` (``lower < upper``) with its 2^d corners."""
    d = len(lower)
    bits = np.array(list(itertools.product((0, 1), repeat=d)), dtype=bool).reshape(-1, d)
    V = np.where(bits, upper, lower).astype(float)
    A = np.zeros((2 * d, d))
    b = np.zeros(2 * d)
    src = np.zeros(2 * d, dtype=np.int64)
    Z = np.zeros((len(V), 2 * d), dtype=bool)
    lo_codes, up_codes = codes if codes is not None else ([lower_code(i) for i in range(d)], [upper_code(i) for i in range(d)])
    for i in range(d):
        A[2 * i, i] = -1.0
        b[2 * i] = -lower[i]
        src[2 * i] = lo_codes[i]
        Z[:, 2 * i] = ~bits[:, i]
        A[2 * i + 1, i] = 1.0
        b[2 * i + 1] = upper[i]
        src[2 * i + 1] = up_codes[i]
        Z[:, 2 * i + 1] = bits[:, i]
    return Cell(A, b, src, V, Z)


def _prune(cell: Cell) -> Cell:
    keep = cell.Z.sum(axis=0) >= cell.dim
    if keep.all():
        return cell
    return Cell(cell.A[keep], cell.b[keep], cell.src[keep], cell.V, cell.Z[:, keep])


def classify(s: np.ndarray, eps: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Masks ``(negative, positive, zero)`` of the signed distances ``s`` with tolerance ``eps``."""
    neg = s < -eps
    pos = s > eps
    return neg, pos, ~(neg | pos)


def split(
    cell: Cell, w: np.ndarray, beta: float, s: np.ndarray, eps: float, code: int
) -> tuple[Cell, Cell]:
    """Split ``cell`` by ``w x + beta = 0`` (``s`` its values at the vertices; both sides must hold
    vertices beyond ``eps``). Returns ``(negative side, positive side)``."""
    d = cell.dim
    neg, pos, zer = classify(s, eps)
    iN = np.flatnonzero(neg)
    iP = np.flatnonzero(pos)
    Z = cell.Z
    common = Z[iN][:, None, :] & Z[iP][None, :, :]  # (nN, nP, m)
    m = Z.shape[1]
    common = common.reshape(-1, m)
    cnt = common.sum(axis=1)
    cand = np.flatnonzero(cnt >= d - 1)
    C = common[cand]
    # number of vertices whose tight set contains each candidate's common set
    inc = C.astype(np.float64) @ Z.T.astype(np.float64)
    contained = (inc >= cnt[cand][:, None] - 0.5).sum(axis=1)
    edge = cand[contained == 2]
    u = iN[edge // len(iP)]
    v = iP[edge % len(iP)]
    Znew = common[edge]
    su, sv = s[u], s[v]
    t = su / (su - sv)
    X = cell.V[u] + t[:, None] * (cell.V[v] - cell.V[u])

    def child(side: np.ndarray, row: np.ndarray, rhs: float) -> Cell:
        keepv = side | zer
        Vc = np.vstack([cell.V[keepv], X])
        Zold = np.hstack([Z[keepv], zer[keepv][:, None]])
        Zn = np.hstack([Znew, np.ones((len(X), 1), dtype=bool)])
        return _prune(
            Cell(
                np.vstack([cell.A, row[None, :]]),
                np.append(cell.b, rhs),
                np.append(cell.src, code),
                Vc,
                np.vstack([Zold, Zn]),
            )
        )

    return child(neg, w, -beta), child(pos, -w, beta)


def cut(cell: Cell, w: np.ndarray, beta: float, code: int, *, vertex_tol: float, scale: float,
        add_touching: bool = False) -> Cell | None:
    """The part of ``cell`` where ``w x + beta <= 0``, or ``None`` if it has empty interior.

    With ``add_touching``, a hyperplane that does not cross the cell but holds at least ``d``
    vertices is still added as a row (it may carry a facet that is also a facet of another row;
    :func:`dedupe` keeps the preferred one)."""
    nw = float(np.linalg.norm(w))
    if nw == 0.0:
        return cell if beta <= 0.0 else None
    s = cell.V @ w + beta
    eps = vertex_tol * nw * scale
    neg, pos, zer = classify(s, eps)
    if not pos.any():
        if add_touching and zer.sum() >= cell.dim:
            return Cell(
                np.vstack([cell.A, w[None, :]]),
                np.append(cell.b, -beta),
                np.append(cell.src, code),
                cell.V,
                np.hstack([cell.Z, zer[:, None]]),
            )
        return cell
    if not neg.any():
        return None
    return split(cell, w, beta, s, eps, code)[0]


def dedupe(cell: Cell) -> Cell:
    """Drop rows whose tight vertex set equals another's (the same facet); the row with the
    highest source code is kept (neurons and network-input faces before bounding-box faces)."""
    m = cell.Z.shape[1]
    if m < 2:
        return cell
    keys = np.packbits(cell.Z, axis=0).T  # (m, bytes)
    order = np.argsort(-cell.src, kind="stable")
    seen: set[bytes] = set()
    keep = np.zeros(m, dtype=bool)
    for i in order:
        k = keys[i].tobytes()
        if k not in seen:
            seen.add(k)
            keep[i] = True
    if keep.all():
        return cell
    return Cell(cell.A[keep], cell.b[keep], cell.src[keep], cell.V, cell.Z[:, keep])


def facet_mask(cell: Cell, *, rank_tol: float = tolerances.REGION_FACET_RANK_TOL) -> np.ndarray:
    """Rows whose tight vertices span ``d - 1`` dimensions (facets), first of equal tight sets only."""
    d = cell.dim
    m = cell.Z.shape[1]
    cnt = cell.Z.sum(axis=0)
    mask = cnt >= d
    if d >= 4:
        # a face with k >= d vertices can still have dimension < d - 1: test the affine rank,
        # batched over the rows with the same number of tight vertices
        span = max(float(np.ptp(cell.V, axis=0).max()), 1e-300)
        idx = np.flatnonzero(mask)
        for k in np.unique(cnt[idx]):
            rows = idx[cnt[idx] == k]
            P = np.stack([cell.V[cell.Z[:, i]] for i in rows])  # (g, k, d)
            D = P[:, 1:, :] - P[:, :1, :]
            sv = np.linalg.svd(D, compute_uv=False)  # (g, min(k-1, d))
            mask[rows] = sv[:, d - 2] > rank_tol * span
    if mask.sum() > 1:
        keys = np.packbits(cell.Z, axis=0).T
        seen: set[bytes] = set()
        for i in range(m):
            if mask[i]:
                k = keys[i].tobytes()
                if k in seen:
                    mask[i] = False
                else:
                    seen.add(k)
    return mask


def inner_radius(cell: Cell, x: np.ndarray) -> float:
    """Radius of the largest ball centred at ``x`` inside the cell's H-representation."""
    norms = np.linalg.norm(cell.A, axis=1)
    slack = cell.b - cell.A @ x
    ok = norms > 0
    if not ok.all() and (slack[~ok] < 0).any():
        return -np.inf
    if not ok.any():
        return np.inf
    return float((slack[ok] / norms[ok]).min())
