"""Test oracles: slow, obviously-correct reference implementations (never used by the toolkit).

:func:`brute_force_patterns` enumerates activation regions by trying every sign vector over all
hidden neurons (2^n of them). For a full pattern every layer is affine, so the pattern's cell is a
polytope; it counts when its Chebyshev ball (one ``scipy.optimize.linprog(method="highs")`` LP)
has radius at least ``REGION_MIN_RADIUS``. The identically-zero convention of the contract: an
active neuron whose composed pre-activation has zero coefficients needs a strictly positive
constant, an inactive one a constant <= 0; otherwise the pattern is not counted. It shares no code
with :mod:`verify.regions`.

``prune=True`` walks the same sign vectors depth first (neurons in layer order) and stops at a
prefix whose polytope already has a radius below the threshold; this is exact (a full pattern's
cell is contained in each prefix's cell, because a neuron's composed pre-activation depends only on
earlier layers) and much faster, and is checked against the plain version in the tests.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator

import numpy as np
from scipy.optimize import linprog

from verify.numeric import tolerances
from verify.network import ReluNetwork


def chebyshev_radius(A: np.ndarray, b: np.ndarray, *, cap: float = 1e3) -> float:
    """Radius of the largest ball in ``{x : A x <= b}`` (``-inf`` if empty), by scipy/HiGHS."""
    d = A.shape[1]
    if len(A) == 0:
        return cap
    norms = np.linalg.norm(A, axis=1)
    c = np.zeros(d + 1)
    c[-1] = -1.0
    res = linprog(
        c, A_ub=np.hstack([A, norms[:, None]]), b_ub=b,
        bounds=[(None, None)] * d + [(0.0, cap)], method="highs",
    )
    if res.status == 2:  # infeasible
        return -np.inf
    if res.status != 0:
        raise RuntimeError(f"oracle LP failed: {res.message}")
    return float(res.x[-1])


def _is_zero(value: np.ndarray, scale: np.ndarray, zero_tol: float) -> np.ndarray:
    return np.abs(value) <= zero_tol * scale


def _layer_rows(W: np.ndarray, b: np.ndarray, M: np.ndarray, m: np.ndarray, zero_tol: float):
    H = W @ M
    beta = W @ m + b
    H = np.where(_is_zero(H, np.abs(W) @ np.abs(M), zero_tol), 0.0, H)
    beta = np.where(_is_zero(beta, np.abs(W) @ np.abs(m) + np.abs(b), zero_tol), 0.0, beta)
    return H, beta


def _neuron_rows(H: np.ndarray, beta: np.ndarray, signs: tuple[bool, ...]):
    """Rows for one layer's signs, or ``None`` when the identically-zero convention excludes them."""
    rows, rhs = [], []
    for j, active in enumerate(signs):
        if not np.any(H[j]):
            if (active and not beta[j] > 0) or (not active and beta[j] > 0):
                return None
            continue
        if active:
            rows.append(-H[j])
            rhs.append(beta[j])
        else:
            rows.append(H[j])
            rhs.append(-beta[j])
    return rows, rhs


def _box_rows(lower: np.ndarray, upper: np.ndarray):
    d = len(lower)
    I = np.eye(d)
    return [*(-I), *I], [*(-lower), *upper]


def brute_force_patterns(
    net: ReluNetwork,
    lower: np.ndarray,
    upper: np.ndarray,
    *,
    min_radius: float = tolerances.REGION_MIN_RADIUS,
    zero_tol: float = tolerances.REGION_ZERO_COEF_TOL,
    prune: bool = False,
) -> list[tuple[bool, ...]]:
    """Activation patterns (all hidden neurons, layer by layer) of the full-dimensional regions."""
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    layers = list(zip(net.weights[:-1], net.biases[:-1]))
    sizes = [W.shape[0] for W, _ in layers]
    if prune:
        return list(_dfs(layers, sizes, lower, upper, min_radius, zero_tol))
    found = []
    for pattern in itertools.product((False, True), repeat=sum(sizes)):
        rows, rhs = _box_rows(lower, upper)
        M, m = np.eye(len(lower)), np.zeros(len(lower))
        ok = True
        start = 0
        for (W, b), n in zip(layers, sizes):
            H, beta = _layer_rows(W, b, M, m, zero_tol)
            signs = pattern[start : start + n]
            nr = _neuron_rows(H, beta, signs)
            if nr is None:
                ok = False
                break
            rows += nr[0]
            rhs += nr[1]
            f = np.array(signs, dtype=float)
            M, m = f[:, None] * H, f * beta
            start += n
        if ok and chebyshev_radius(np.array(rows), np.array(rhs)) >= min_radius:
            found.append(tuple(pattern))
    return found


def _dfs(layers, sizes, lower, upper, min_radius, zero_tol) -> Iterator[tuple[bool, ...]]:
    rows0, rhs0 = _box_rows(lower, upper)
    d = len(lower)

    def rec(k: int, j: int, prefix: tuple[bool, ...], rows, rhs, M, m, H, beta, layer_signs):
        if k == len(layers):
            yield prefix
            return
        if j == 0:
            W, b = layers[k]
            H, beta = _layer_rows(W, b, M, m, zero_tol)
        for active in (False, True):
            nr = _neuron_rows(H[j : j + 1], beta[j : j + 1], (active,))
            if nr is None:
                continue
            r2, h2 = rows + nr[0], rhs + nr[1]
            if nr[0] and chebyshev_radius(np.array(r2), np.array(h2)) < min_radius:
                continue
            signs = layer_signs + (active,)
            if j + 1 == sizes[k]:
                f = np.array(signs, dtype=float)
                yield from rec(k + 1, 0, prefix + (active,), r2, h2, f[:, None] * H, f * beta, None, None, ())
            else:
                yield from rec(k, j + 1, prefix + (active,), r2, h2, M, m, H, beta, signs)

    if chebyshev_radius(np.array(rows0), np.array(rhs0)) < min_radius:
        return
    yield from rec(0, 0, (), rows0, rhs0, np.eye(d), np.zeros(d), None, None, ())
