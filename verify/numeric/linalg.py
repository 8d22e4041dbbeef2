r"""Exact linear algebra on small dense rational matrices (shared by :mod:`verify.gains` and
:mod:`verify.direct`).

A matrix is a tuple of rows of :class:`fractions.Fraction` (:data:`Mat`), a vector a tuple of
Fractions (:data:`Vec`): hashable, immutable, and what a :class:`~verify.gains.Gain` holds. The
elementary operations (sums, products, transposes) are plain Fraction arithmetic; determinants,
linear solves and inverses go through python-flint's ``fmpq_mat`` (exact, fraction-free
elimination in C). Every result is an exact rational and unique (the determinant, the solution of
a non-singular system, the inverse), so it does not depend on which elimination computed it.

A singular system raises :class:`~verify.errors.IllPosedError`, with the caller's message.
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction

import numpy as np
from flint import fmpq, fmpq_mat

from verify.errors import IllPosedError

__all__ = [
    "Mat",
    "Vec",
    "add",
    "det",
    "eye",
    "inverse",
    "inverse_diagonal",
    "is_psd",
    "leading_minors",
    "matmul",
    "scale",
    "solve",
    "solve_lyapunov",
    "to_floats",
    "transpose",
]

#: An exact vector.
Vec = tuple[Fraction, ...]
#: An exact matrix, as a tuple of rows.
Mat = tuple[tuple[Fraction, ...], ...]


def _to_flint(rows: Sequence[Sequence[Fraction]]) -> fmpq_mat:
    m = len(rows)
    n = len(rows[0]) if m else 0
    return fmpq_mat(m, n, [fmpq(x.numerator, x.denominator) for r in rows for x in r])


def _from_flint(q: fmpq) -> Fraction:
    return Fraction(int(q.p), int(q.q))


def eye(n: int, c: Fraction = Fraction(1)) -> Mat:
    """The n x n matrix ``c I``.

    Parameters
    ----------
    n
        Size.
    c
        Diagonal value (default 1).
    """
    return tuple(tuple(c if i == j else Fraction(0) for j in range(n)) for i in range(n))


def transpose(X: Mat) -> Mat:
    """The transpose of ``X``."""
    return tuple(zip(*X))


def matmul(X: Mat, Y: Mat) -> Mat:
    """The product ``X Y``, exactly."""
    Yt = transpose(Y)
    return tuple(tuple(sum((a * b for a, b in zip(r, c)), Fraction(0)) for c in Yt) for r in X)


def add(*Xs: Mat) -> Mat:
    """The entrywise sum of matrices of equal shape."""
    return tuple(tuple(sum(vals, Fraction(0)) for vals in zip(*rows)) for rows in zip(*Xs))


def scale(c: Fraction, X: Mat) -> Mat:
    """The product ``c X`` of a rational and a matrix."""
    return tuple(tuple(c * x for x in r) for r in X)


def det(X: Mat) -> Fraction:
    """The determinant of a square matrix, exactly (``fmpq_mat.det``)."""
    if not X:
        return Fraction(1)
    return _from_flint(_to_flint(X).det())


def solve(A: Sequence[Sequence[Fraction]], b: Sequence[Fraction]) -> list[Fraction] | None:
    """The exact solution ``x`` of the square system ``A x = b``, or None when ``A`` is singular.

    Parameters
    ----------
    A
        n x n coefficients (rows).
    b
        Right-hand side, length n.
    """
    n = len(A)
    if n == 0:
        return []
    try:
        x = _to_flint(A).solve(_to_flint([[bi] for bi in b]))
    except ZeroDivisionError:  # flint: "singular matrix in solve()"
        return None
    return [_from_flint(x[i, 0]) for i in range(n)]


def inverse(X: Mat, what: str = "matrix to invert") -> Mat:
    """The exact inverse of a square matrix.

    Raises
    ------
    IllPosedError
        ``"<what> is singular"``.
    """
    n = len(X)
    try:
        Y = _to_flint(X).inv()
    except ZeroDivisionError:
        raise IllPosedError(f"{what} is singular") from None
    return tuple(tuple(_from_flint(Y[i, j]) for j in range(n)) for i in range(n))


def inverse_diagonal(X: Sequence[Sequence[Fraction]], name: str) -> list[Fraction]:
    """The diagonal of ``X^{-1}``, exactly, for a positive definite ``X``.

    Raises
    ------
    IllPosedError
        ``"<name>: singular"``, or ``"<name>: not positive definite"`` when a diagonal entry of the
        inverse is not positive (a necessary condition of positive definiteness).
    """
    n = len(X)
    try:
        Y = _to_flint(X).inv()
    except ZeroDivisionError:
        raise IllPosedError(f"{name}: singular") from None
    d = [_from_flint(Y[i, i]) for i in range(n)]
    if any(x <= 0 for x in d):
        raise IllPosedError(f"{name}: not positive definite")
    return d


def solve_lyapunov(F: Mat, C: Mat) -> Mat:
    r"""The symmetric ``X`` with :math:`F X + X F^\top = C`, exactly (``C`` symmetric).

    A linear system in the n(n+1)/2 entries of the upper triangle of X.

    Raises
    ------
    IllPosedError
        The equation is singular (two eigenvalues of F sum to zero).
    """
    n = len(F)
    idx = [(i, j) for i in range(n) for j in range(i, n)]
    pos = {ij: k for k, ij in enumerate(idx)}

    def var(i: int, j: int) -> int:
        return pos[(i, j) if i <= j else (j, i)]

    rows = []
    rhs = []
    for i, j in idx:
        row = [Fraction(0)] * len(idx)
        for k in range(n):
            row[var(k, j)] += F[i][k]
            row[var(i, k)] += F[j][k]
        rows.append(row)
        rhs.append(C[i][j])
    sol = solve(rows, rhs)
    if sol is None:
        raise IllPosedError("Lyapunov equation is singular (two eigenvalues sum to zero)")
    return tuple(tuple(sol[var(i, j)] for j in range(n)) for i in range(n))


def leading_minors(X: Mat) -> tuple[Fraction, ...]:
    """The leading principal minors of ``X`` (all > 0 iff a symmetric X is positive definite)."""
    return tuple(det(tuple(r[:k] for r in X[:k])) for k in range(1, len(X) + 1))


def is_psd(X: Mat) -> bool:
    """Exact test of X ⪰ 0 (X symmetric): symmetric elimination with a positive diagonal pivot.

    X ⪰ 0 iff every diagonal entry is >= 0 and, for a pivot X_kk > 0, the Schur complement is
    ⪰ 0; if every diagonal entry is 0, iff X = 0 (else a 2x2 principal minor is negative).
    """
    S = [list(r) for r in X]
    while S:
        m = len(S)
        diag = [S[i][i] for i in range(m)]
        if any(d < 0 for d in diag):
            return False
        k = max(range(m), key=lambda i: diag[i])
        p = diag[k]
        if p == 0:
            return all(x == 0 for r in S for x in r)
        rest = [i for i in range(m) if i != k]
        S = [[S[i][j] - S[i][k] * S[k][j] / p for j in rest] for i in rest]
    return True


def to_floats(X: Mat | Vec) -> np.ndarray:
    """Nearest doubles of an exact vector (shape ``(n,)``) or matrix (``(m, n)``)."""
    if X and isinstance(X[0], tuple):
        return np.array([[float(x) for x in r] for r in X], dtype=float)  # type: ignore[union-attr]
    return np.array([float(x) for x in X], dtype=float)  # type: ignore[arg-type]
