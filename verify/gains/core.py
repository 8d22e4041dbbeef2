r"""Feedback gains and Lyapunov matrices for the flat dynamics, with exact validation.

The flat dynamics are the chain of integrators :math:`\dot z = Az + Bv` (Brunovsky form). A *gain*
is a feedback :math:`v = Kz`, a Lyapunov matrix :math:`P` and a decay rate :math:`\kappa` such that
(eq:CLF_derivative, with :math:`V(z) = z^\top P z`)

.. math::

    (A+BK)^\top P + P(A+BK) \preceq -\kappa P, \qquad P = P^\top \succ 0 .

Where the numbers come from (``kind``):

``lmi``
    eq:LMIGainPara, :math:`\Upsilon A^\top + A\Upsilon - 2BB^\top \preceq -2\kappa\Upsilon`,
    :math:`\Upsilon \succ 0`, :math:`P = \Upsilon^{-1}`, :math:`K = -B^\top P` (eq:gainPara), with the
    objective *max log det* :math:`\Upsilon`, which has a closed form (see :func:`lmi_gain`).
``lqr``
    the continuous-time LQR gain :math:`K = -R^{-1}B^\top X`, :math:`P = X` the stabilising CARE
    solution (:func:`lqr_gain`).
``lyapunov``
    a given :math:`K` with :math:`P` from :math:`(A+BK)^\top P + P(A+BK) + M = 0`
    (:func:`lyapunov_gain`).
``mpc``
    Proposition 3: :math:`K^*` the LQR gain, :math:`M = Q + K^{*\top}RK^* + \delta I`
    (eq:MatrixM_MPC) and :math:`P^*` from eq:GainP_MPC (:func:`mpc_gain`).
``preset``
    explicit numbers from a ``gains.toml`` file (e.g. the paper's printed :math:`P`).

**Exact numbers.** A :class:`Gain` *is* its exact rationals ``K_exact``, ``P_exact``,
``kappa_exact``; the float arrays ``K``, ``P``, ``kappa`` are their nearest doubles, for numerics.
The rationals are decimal fractions (from the decimal strings of a file, or rounded by the
builders to :data:`~verify.numeric.tolerances.GAIN_DIGITS` significant digits) or exact ratios, and
:meth:`Gain.to_dict` writes them exactly (``"0.214"``, or ``"p/q"`` when not a finite decimal).
A float *input* is read as the decimal its ``repr`` spells (what ``json.dumps`` writes), so that
every check is on the numbers a certificate will contain. Every builder re-validates its output with
:func:`validate_gain` in exact rational arithmetic and never returns an unvalidated gain.

**Files.** ``models/<name>/gains.toml`` holds named presets; see :func:`load_gain` for the schema.
"""

from __future__ import annotations

import decimal
import logging
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from decimal import Decimal
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import scipy.linalg

from verify.numeric import tolerances as tol
from verify.errors import DimensionError, IllPosedError, InputError, SolverError, check_shape
from verify.numeric.limits import check_decimal_exponent, check_number_text

__all__ = [
    "GAIN_KINDS",
    "Gain",
    "GainCheck",
    "LyapunovMismatch",
    "brunovsky",
    "decay_rate",
    "default_gain_name",
    "gain_from_spec",
    "list_gains",
    "lmi_gain",
    "load_gain",
    "lqr_gain",
    "lyapunov_gain",
    "lyapunov_mismatch",
    "mpc_gain",
    "validate_gain",
]

logger = logging.getLogger(__name__)

#: The kinds of :class:`Gain`, i.e. where its numbers come from.
GAIN_KINDS = ("lmi", "lqr", "lyapunov", "mpc", "preset")

Vec = tuple[Fraction, ...]
Mat = tuple[tuple[Fraction, ...], ...]

# ================================================================================================
# Exact rational helpers (small dense matrices as tuples of Fractions)
# ================================================================================================


def _to_fraction(x: Any, name: str) -> Fraction:
    """One exact rational from an int, Fraction, Decimal, decimal/"p/q" string or float.

    A float is read as the decimal its ``repr`` spells (the shortest string that round-trips).
    """
    if isinstance(x, bool):
        raise InputError(f"{name}: expected a number, found a boolean")
    if isinstance(x, Fraction):
        return x
    if isinstance(x, (int, np.integer)):
        return Fraction(int(x))
    if isinstance(x, Decimal):
        if not x.is_finite():
            raise InputError(f"{name}: expected a finite number, found {x}")
        t = x.as_tuple()
        check_decimal_exponent(int(t.exponent), len(t.digits), name, str(x))
        return Fraction(x)
    if isinstance(x, (float, np.floating)):
        xf = float(x)
        if not math.isfinite(xf):
            raise InputError(f"{name}: expected a finite number, found {xf}")
        return Fraction(repr(xf))
    if isinstance(x, str):
        s = x.strip()
        check_number_text(s, name)  # before Decimal/Fraction build 10**e for "1e99999999"
        try:
            if "/" in s:
                f = Fraction(s)
            else:
                d = Decimal(s)
                if not d.is_finite():
                    raise InputError(f"{name}: expected a finite number, found {x!r}")
                f = Fraction(d)
        except (ValueError, ZeroDivisionError, decimal.InvalidOperation):
            raise InputError(f"{name}: expected a decimal or 'p/q' string, found {x!r}") from None
        return f
    raise InputError(f"{name}: expected a number, found {type(x).__name__}")


def _vector(x: Any, name: str) -> Vec:
    a = x.tolist() if isinstance(x, np.ndarray) else x
    if isinstance(a, (str, bytes)) or not isinstance(a, Sequence):
        raise DimensionError(f"{name}: expected a list of numbers, found {type(a).__name__}")
    if any(isinstance(e, (list, tuple)) for e in a):
        raise DimensionError(f"{name}: expected a flat list of numbers, found a nested list")
    return tuple(_to_fraction(e, f"{name}[{i}]") for i, e in enumerate(a))


def _matrix(x: Any, name: str) -> Mat:
    a = x.tolist() if isinstance(x, np.ndarray) else x
    if isinstance(a, (str, bytes)) or not isinstance(a, Sequence) or len(a) == 0:
        raise DimensionError(f"{name}: expected a non-empty list of rows")
    rows = []
    for i, r in enumerate(a):
        if isinstance(r, (str, bytes)) or not isinstance(r, Sequence):
            raise DimensionError(f"{name}: row {i} is not a list")
        rows.append(_vector(r, f"{name}[{i}]"))
    if len({len(r) for r in rows}) != 1:
        raise DimensionError(f"{name}: rows of unequal length {[len(r) for r in rows]}")
    return tuple(rows)


def _is_finite_decimal(f: Fraction) -> bool:
    d = f.denominator
    for p in (2, 5):
        while d % p == 0:
            d //= p
    return d == 1


def _decimal_parts(f: Fraction) -> tuple[int, int]:
    """(N, k) with f = N / 10**k, k minimal; f must be a finite decimal."""
    k = 0
    while (f * 10**k).denominator != 1:
        k += 1
    return int(f * 10**k), k


def _sig_digits(f: Fraction) -> int | None:
    """Significant digits of a finite decimal (None if f is not one)."""
    if not _is_finite_decimal(f):
        return None
    if f == 0:
        return 1
    s = str(abs(_decimal_parts(f)[0])).rstrip("0")
    return len(s)


def _fraction_str(f: Fraction) -> str:
    """The exact decimal string of ``f`` (``"-0.394"``), or ``"p/q"`` if it is not a finite decimal."""
    if not _is_finite_decimal(f):
        return f"{f.numerator}/{f.denominator}"
    num, k = _decimal_parts(f)
    sign = "-" if num < 0 else ""
    digits = str(abs(num))
    if k == 0:
        return sign + digits
    digits = digits.rjust(k + 1, "0")
    return f"{sign}{digits[:-k]}.{digits[-k:]}"


def _round_sig(f: Fraction, digits: int, rounding: str = decimal.ROUND_HALF_EVEN) -> Fraction:
    """``f`` rounded to ``digits`` significant decimal digits (exactly, from the rational)."""
    if f == 0:
        return Fraction(0)
    ctx = decimal.Context(prec=digits, rounding=rounding)
    return Fraction(ctx.divide(Decimal(f.numerator), Decimal(f.denominator)))


def _publishable(f: Fraction, digits: int) -> Fraction:
    """``f`` itself if it is a short finite decimal, else rounded to ``digits`` significant digits."""
    sd = _sig_digits(f)
    if sd is not None and sd <= tol.GAIN_EXACT_MAX_DIGITS:
        return f
    return _round_sig(f, digits)


def _eye(n: int, c: Fraction = Fraction(1)) -> Mat:
    return tuple(tuple(c if i == j else Fraction(0) for j in range(n)) for i in range(n))


def _t(X: Mat) -> Mat:
    return tuple(zip(*X))


def _mm(X: Mat, Y: Mat) -> Mat:
    Yt = _t(Y)
    return tuple(tuple(sum((a * b for a, b in zip(r, c)), Fraction(0)) for c in Yt) for r in X)


def _add(*Xs: Mat) -> Mat:
    return tuple(tuple(sum(vals, Fraction(0)) for vals in zip(*rows)) for rows in zip(*Xs))


def _scale(c: Fraction, X: Mat) -> Mat:
    return tuple(tuple(c * x for x in r) for r in X)


def _det(X: Mat) -> Fraction:
    """Determinant by Gaussian elimination with row pivoting, in exact arithmetic."""
    M = [list(r) for r in X]
    n = len(M)
    det = Fraction(1)
    for c in range(n):
        p = next((r for r in range(c, n) if M[r][c] != 0), None)
        if p is None:
            return Fraction(0)
        if p != c:
            M[c], M[p] = M[p], M[c]
            det = -det
        det *= M[c][c]
        for r in range(c + 1, n):
            if M[r][c] != 0:
                f = M[r][c] / M[c][c]
                for j in range(c, n):
                    M[r][j] -= f * M[c][j]
    return det


def _solve(Aq: list[list[Fraction]], b: list[Fraction]) -> list[Fraction] | None:
    """Exact solution of a square linear system (None if singular)."""
    n = len(Aq)
    M = [list(r) + [bi] for r, bi in zip(Aq, b)]
    for c in range(n):
        p = next((r for r in range(c, n) if M[r][c] != 0), None)
        if p is None:
            return None
        M[c], M[p] = M[p], M[c]
        piv = M[c][c]
        M[c] = [x / piv for x in M[c]]
        for r in range(n):
            if r != c and M[r][c] != 0:
                f = M[r][c]
                M[r] = [x - f * y for x, y in zip(M[r], M[c])]
    return [M[r][n] for r in range(n)]


def _inv(X: Mat) -> Mat:
    n = len(X)
    cols = []
    for j in range(n):
        e = [Fraction(int(i == j)) for i in range(n)]
        s = _solve([list(r) for r in X], e)
        if s is None:
            raise IllPosedError("matrix to invert is singular")
        cols.append(s)
    return tuple(tuple(cols[j][i] for j in range(n)) for i in range(n))


def _lyap_exact(F: Mat, C: Mat) -> Mat:
    """The symmetric X with F X + X F' = C, solved exactly (C symmetric)."""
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
    sol = _solve(rows, rhs)
    if sol is None:
        raise IllPosedError("Lyapunov equation is singular (two eigenvalues sum to zero)")
    return tuple(tuple(sol[var(i, j)] for j in range(n)) for i in range(n))


def _leading_minors(X: Mat) -> tuple[Fraction, ...]:
    return tuple(_det(tuple(r[:k] for r in X[:k])) for k in range(1, len(X) + 1))


def _is_psd_exact(X: Mat) -> bool:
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


def _floats(X: Mat | Vec) -> np.ndarray:
    """Nearest doubles of an exact vector or matrix."""
    if X and isinstance(X[0], tuple):
        return np.array([[float(x) for x in r] for r in X], dtype=float)  # type: ignore[union-attr]
    return np.array([float(x) for x in X], dtype=float)  # type: ignore[arg-type]


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float, copy=True)
    a.setflags(write=False)
    return a


def _num(f: Fraction) -> str:
    """A short human-readable form of an exact number, for messages."""
    return f"{float(f):.6g}"


# ================================================================================================
# Dynamics helpers
# ================================================================================================


def brunovsky(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The chain of ``n`` integrators: ``A`` with ones on the superdiagonal, ``B = e_n`` (n x 1)."""
    if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 1:
        raise InputError(f"n: expected a positive integer, found {n!r}")
    from verify.model import brunovsky as chain

    A, B = chain(int(n))
    return np.array(A), np.array(B)  # writable copies, as before


def _check_ab(A: Any, B: Any) -> tuple[np.ndarray, np.ndarray]:
    """Float copies of A (n x n) and B (n x 1; a length-n vector is accepted)."""
    try:
        Af = np.asarray(A, dtype=float)
        Bf = np.asarray(B, dtype=float)
    except (TypeError, ValueError):
        raise InputError("A, B: expected numeric arrays") from None
    if Af.ndim != 2 or Af.shape[0] != Af.shape[1]:
        raise DimensionError(f"A: expected a square matrix, found shape {Af.shape}")
    n = Af.shape[0]
    if Bf.ndim == 1:
        Bf = Bf.reshape(-1, 1)
    check_shape("B", Bf.shape, (n, 1))
    if not (np.all(np.isfinite(Af)) and np.all(np.isfinite(Bf))):
        raise InputError("A, B: expected finite entries")
    return Af, Bf


def _exact_ab(A: Any, B: Any) -> tuple[Mat, Mat]:
    if isinstance(A, np.ndarray) and A.dtype == object or isinstance(A, (list, tuple)):
        Aq = _matrix(A, "A")
        Bq_raw = B.tolist() if isinstance(B, np.ndarray) else B
        Bq = _matrix([[b] for b in Bq_raw] if Bq_raw and not isinstance(Bq_raw[0], (list, tuple))
                     else Bq_raw, "B")
        n = len(Aq)
        check_shape("A", (len(Aq), len(Aq[0])), (n, n))
        check_shape("B", (len(Bq), len(Bq[0])), (n, 1))
        return Aq, Bq
    Af, Bf = _check_ab(A, B)
    return _matrix(Af, "A"), _matrix(Bf, "B")


def decay_rate(A: Any, B: Any, K: Any, P: Any) -> float:
    r"""Largest :math:`\kappa` with :math:`(A+BK)^\top P + P(A+BK) \preceq -\kappa P` (floats).

    It is the least generalised eigenvalue of the pair :math:`(-N, P)`,
    :math:`N = (A+BK)^\top P + P(A+BK)`; information only (exact checks: :func:`validate_gain`).

    Raises
    ------
    IllPosedError
        If ``P`` is not (numerically) positive definite.
    """
    Af, Bf = _check_ab(A, B)
    Kf = np.asarray(K, dtype=float).reshape(1, -1)
    Pf = np.asarray(P, dtype=float)
    Pf = (Pf + Pf.T) / 2
    Acl = Af + Bf @ Kf
    N = Acl.T @ Pf + Pf @ Acl
    try:
        return float(scipy.linalg.eigh(-(N + N.T) / 2, Pf, eigvals_only=True).min())
    except np.linalg.LinAlgError:
        raise IllPosedError("P is not positive definite (generalised eigenvalues undefined)") from None


# ================================================================================================
# Results
# ================================================================================================


@dataclass(frozen=True)
class Gain:
    r"""A feedback gain with its Lyapunov matrix and decay rate.

    The exact rationals are the gain; the float arrays are derived from them.

    Parameters
    ----------
    name
        Preset or recipe name (``"paper_clf"``, ``"lmi_k0.1"``...).
    kind
        One of :data:`GAIN_KINDS`.
    K_exact
        Feedback ``v = K z`` (length n), exact.
    P_exact
        Lyapunov matrix (n x n), exact.
    kappa_exact
        Decay rate of eq:CLF_derivative, exact.
    objective
        How the numbers were chosen (``"max log det Upsilon"``, ``"LQR (CARE)"``...).
    notes
        Free-text provenance and comparisons, one sentence each.
    params
        Recipe parameters (exact decimal strings, JSON-able), e.g. ``Q``, ``R``, ``delta``.
    stage_cost
        ``(Q, R)`` exact, for an MPC terminal cost: :func:`validate_gain` then also checks
        :math:`(A+BK)^\top P + P(A+BK) + Q + K^\top R K \preceq 0` (Proposition 3 b).

    Attributes
    ----------
    K, P : numpy.ndarray
        Nearest doubles of ``K_exact`` (shape ``(n,)``) and ``P_exact`` (``(n, n)``), read-only.
    kappa : float
        Nearest double of ``kappa_exact``.
    n : int
        State dimension.
    """

    name: str
    kind: str
    K_exact: Vec
    P_exact: Mat
    kappa_exact: Fraction
    objective: str = ""
    notes: tuple[str, ...] = ()
    params: Mapping[str, Any] = field(default_factory=dict)
    stage_cost: tuple[Mat, Fraction] | None = None
    K: np.ndarray = field(init=False, repr=False, compare=False)
    P: np.ndarray = field(init=False, repr=False, compare=False)
    kappa: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.kind not in GAIN_KINDS:
            raise InputError(f"gain '{self.name}': kind: expected one of {', '.join(GAIN_KINDS)}, "
                             f"found {self.kind!r}")
        P = _matrix(self.P_exact, f"gain '{self.name}': P")
        n = len(P)
        check_shape(f"gain '{self.name}': P", (n, len(P[0])), (n, n))
        K = _vector(self.K_exact, f"gain '{self.name}': K")
        check_shape(f"gain '{self.name}': K", (len(K),), (n,))
        kappa = _to_fraction(self.kappa_exact, f"gain '{self.name}': kappa")
        object.__setattr__(self, "P_exact", P)
        object.__setattr__(self, "K_exact", K)
        object.__setattr__(self, "kappa_exact", kappa)
        object.__setattr__(self, "notes", tuple(self.notes))
        object.__setattr__(self, "params", dict(self.params))
        if self.stage_cost is not None:
            Q = _matrix(self.stage_cost[0], f"gain '{self.name}': stage_cost Q")
            check_shape(f"gain '{self.name}': stage_cost Q", (len(Q), len(Q[0])), (n, n))
            R = _to_fraction(self.stage_cost[1], f"gain '{self.name}': stage_cost R")
            object.__setattr__(self, "stage_cost", (Q, R))
        object.__setattr__(self, "K", _readonly(_floats(K)))
        object.__setattr__(self, "P", _readonly(_floats(P)))
        object.__setattr__(self, "kappa", float(kappa))

    @property
    def n(self) -> int:
        return len(self.P_exact)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict; every number an exact decimal string (or ``"p/q"``)."""
        return {
            "name": self.name,
            "kind": self.kind,
            "K": [_fraction_str(k) for k in self.K_exact],
            "P": [[_fraction_str(x) for x in r] for r in self.P_exact],
            "kappa": _fraction_str(self.kappa_exact),
            "objective": self.objective,
            "notes": list(self.notes),
            "params": dict(self.params),
            "stage_cost": None if self.stage_cost is None else {
                "Q": [[_fraction_str(x) for x in r] for r in self.stage_cost[0]],
                "R": _fraction_str(self.stage_cost[1]),
            },
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Gain:
        """Inverse of :meth:`to_dict` (numbers may also be JSON numbers, read as their decimals)."""
        allowed = {"name", "kind", "K", "P", "kappa", "objective", "notes", "params", "stage_cost"}
        if not isinstance(d, Mapping):
            raise InputError(f"gain: expected an object, found {type(d).__name__}")
        unknown = set(d) - allowed
        if unknown:
            raise InputError(f"gain: unknown keys {sorted(unknown)} (allowed: {sorted(allowed)})")
        missing = {"name", "kind", "K", "P", "kappa"} - set(d)
        if missing:
            raise InputError(f"gain: missing keys {sorted(missing)}")
        name = str(d["name"])
        sc = d.get("stage_cost")
        stage = None
        if sc is not None:
            if not isinstance(sc, Mapping) or set(sc) != {"Q", "R"}:
                raise InputError(f"gain '{name}': stage_cost: expected {{'Q': ..., 'R': ...}}")
            stage = (_matrix(sc["Q"], f"gain '{name}': stage_cost Q"),
                     _to_fraction(sc["R"], f"gain '{name}': stage_cost R"))
        return cls(
            name=name,
            kind=str(d["kind"]),
            K_exact=_vector(d["K"], f"gain '{name}': K"),
            P_exact=_matrix(d["P"], f"gain '{name}': P"),
            kappa_exact=_to_fraction(d["kappa"], f"gain '{name}': kappa"),
            objective=str(d.get("objective", "")),
            notes=tuple(str(s) for s in d.get("notes", ())),
            params=dict(d.get("params", {})),
            stage_cost=stage,
        )


@dataclass(frozen=True)
class GainCheck:
    r"""Outcome of :func:`validate_gain` (which raises on any failure of a required condition).

    Attributes
    ----------
    name
        The gain's name.
    n
        State dimension.
    kappa
        The validated decay rate (exact).
    P_leading_minors
        Leading principal minors of P, exact (all > 0: P ≻ 0 by Sylvester's criterion).
    decay_strict
        ``True`` if :math:`S = -((A+BK)^\top P + P(A+BK) + \kappa P) \succ 0` (leading minors),
        ``False`` if only :math:`S \succeq 0` (exact symmetric elimination).
    lmi_holds
        Whether :math:`(A+BK)^\top P + P(A+BK) \preceq -2\kappa P` holds exactly: eq:LMIGainPara in
        P-form (equivalent to the Upsilon-form by congruence with P when ``K = -B'P``). Information.
    K_is_minus_BtP
        Whether ``K = -B'P`` exactly (eq:gainPara). Information.
    stage_cost_holds
        For a gain with a stage cost: the exact check of
        :math:`(A+BK)^\top P + P(A+BK) + Q + K^\top RK \preceq 0` (raised on failure); else ``None``.
    kappa_max
        Largest decay rate these P, K certify, in floating point (information only; nan if the
        float eigensolver fails on an exactly positive definite but ill-conditioned P).
    """

    name: str
    n: int
    kappa: Fraction
    P_leading_minors: tuple[Fraction, ...]
    decay_strict: bool
    lmi_holds: bool
    K_is_minus_BtP: bool
    stage_cost_holds: bool | None
    kappa_max: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "n": self.n,
            "kappa": _fraction_str(self.kappa),
            "P_leading_minors": [_fraction_str(m) for m in self.P_leading_minors],
            "decay_strict": self.decay_strict,
            "lmi_holds": self.lmi_holds,
            "K_is_minus_BtP": self.K_is_minus_BtP,
            "stage_cost_holds": self.stage_cost_holds,
            "kappa_max": self.kappa_max,
        }


# ================================================================================================
# Exact validation
# ================================================================================================


def validate_gain(A: Any, B: Any, gain: Gain) -> GainCheck:
    r"""Validate a gain exactly, on the rationals it holds.

    Checks, in exact arithmetic (:class:`fractions.Fraction`; ``A``, ``B`` taken as the decimals
    their float entries spell, or exact if given as Fractions):

    1. shapes: ``A`` n x n, ``B`` n x 1, ``P`` n x n, ``K`` of length n;
    2. ``P`` symmetric, entry by entry;
    3. ``P ≻ 0``: every leading principal minor > 0 (Sylvester);
    4. ``kappa > 0`` and the decay condition eq:CLF_derivative,
       :math:`S = -((A+BK)^\top P + P(A+BK) + \kappa P) \succeq 0` (leading minors for ≻, else the
       exact symmetric elimination of :func:`_is_psd_exact`, the exact criterion for ⪰);
    5. with a stage cost ``(Q, R)``: :math:`(A+BK)^\top P + P(A+BK) + Q + K^\top RK \preceq 0`.

    Returns
    -------
    GainCheck

    Raises
    ------
    DimensionError
        Wrong shapes (message names the field).
    IllPosedError
        A failed condition, e.g. ``gain 'x': P is not positive definite (leading minor 2 = -0.01)``.
    """
    name = gain.name
    Aq, Bq = _exact_ab(A, B)
    n = len(Aq)
    check_shape(f"gain '{name}': P", (len(gain.P_exact), len(gain.P_exact[0])), (n, n))
    check_shape(f"gain '{name}': K", (len(gain.K_exact),), (n,))
    P, K, kappa = gain.P_exact, gain.K_exact, gain.kappa_exact
    for i in range(n):
        for j in range(i + 1, n):
            if P[i][j] != P[j][i]:
                raise IllPosedError(
                    f"gain '{name}': P is not symmetric (P[{i}][{j}] = {_fraction_str(P[i][j])} "
                    f"!= P[{j}][{i}] = {_fraction_str(P[j][i])})")
    minors = _leading_minors(P)
    for k, m in enumerate(minors, start=1):
        if m <= 0:
            raise IllPosedError(
                f"gain '{name}': P is not positive definite (leading minor {k} = {_num(m)})")
    if kappa <= 0:
        raise IllPosedError(f"gain '{name}': kappa must be > 0, found {_fraction_str(kappa)}")

    Kr: Mat = (K,)
    Acl = _add(Aq, _mm(Bq, Kr))
    N = _add(_mm(_t(Acl), P), _mm(P, Acl))
    try:
        kappa_max = decay_rate(_floats(Aq), _floats(Bq), _floats(K), _floats(P))
    except IllPosedError:  # P exactly PD but too ill-conditioned for the float eigensolver
        kappa_max = float("nan")

    S = _scale(Fraction(-1), _add(N, _scale(kappa, P)))
    strict = all(m > 0 for m in _leading_minors(S))
    if not strict and not _is_psd_exact(S):
        raise IllPosedError(
            f"gain '{name}': decay condition (A+BK)'P + P(A+BK) <= -kappa P fails for kappa = "
            f"{_fraction_str(kappa)} (largest kappa for this P and K: {kappa_max:.6g})")
    lmi = _is_psd_exact(_scale(Fraction(-1), _add(N, _scale(2 * kappa, P))))
    BtP = _mm(_t(Bq), P)[0]
    k_is = all(k == -b for k, b in zip(K, BtP))

    stage_ok: bool | None = None
    if gain.stage_cost is not None:
        Q, R = gain.stage_cost
        KtRK = _scale(R, _mm(_t(Kr), Kr))
        T = _scale(Fraction(-1), _add(N, Q, KtRK))
        stage_ok = _is_psd_exact(T)
        if not stage_ok:
            raise IllPosedError(
                f"gain '{name}': terminal-cost inequality (A+BK)'P + P(A+BK) + Q + K'RK <= 0 fails "
                f"(least eigenvalue of its negative: {np.linalg.eigvalsh(_floats(T)).min():.6g})")
    logger.debug("gain %r validated exactly: kappa=%s (max %.6g), strict=%s, lmi=%s", name,
                 _fraction_str(kappa), kappa_max, strict, lmi)
    return GainCheck(name=name, n=n, kappa=kappa, P_leading_minors=minors, decay_strict=strict,
                     lmi_holds=lmi, K_is_minus_BtP=k_is, stage_cost_holds=stage_ok,
                     kappa_max=kappa_max)


# ================================================================================================
# Builders
# ================================================================================================


def _digits_arg(digits: Any) -> int:
    if isinstance(digits, bool) or not isinstance(digits, (int, np.integer)) or not 1 <= digits <= 40:
        raise InputError(f"digits: expected an integer in 1..40, found {digits!r}")
    return int(digits)


def _backoff_arg(backoff: Any) -> float:
    if not isinstance(backoff, (int, float)) or not 0 < backoff < 0.1:
        raise InputError(f"backoff: expected 0 < backoff < 0.1, found {backoff!r}")
    return float(backoff)


def _antistable(F: Mat) -> bool:
    """All eigenvalues of F in the open right half-plane (exact for triangular F)."""
    n = len(F)
    if all(F[i][j] == 0 for i in range(n) for j in range(i)) or all(
            F[i][j] == 0 for i in range(n) for j in range(i + 1, n)):
        return all(F[i][i] > 0 for i in range(n))
    return bool(np.all(np.linalg.eigvals(_floats(F)).real > 0))


def _kappa_arg(kappa: Any, name: str = "kappa") -> Fraction:
    k = _to_fraction(kappa, name)
    if k <= 0:
        raise IllPosedError(f"{name}: expected > 0, found {_fraction_str(k)}")
    return k


def _sym_publish(X: Mat, digits: int, *, force_round: bool = False) -> Mat:
    """Symmetric publishable copy: the upper triangle rounded, mirrored (exactly symmetric).

    Entries that are short finite decimals are kept exactly unless ``force_round`` (used for
    values that come from floating point, whose repr decimals carry no meaning past ``digits``).
    """
    n = len(X)
    rnd = (lambda f: _round_sig(f, digits)) if force_round else (lambda f: _publishable(f, digits))
    up = {(i, j): rnd(X[i][j]) for i in range(n) for j in range(i, n)}
    return tuple(tuple(up[(min(i, j), max(i, j))] for j in range(n)) for i in range(n))


def _auto_kappa(A: Any, B: Any, make: Callable[[Fraction], Gain], K: Vec, P: Mat,
                kappa: Any | None, backoff: float) -> tuple[Gain, GainCheck]:
    """Build and validate a gain whose kappa is given, or chosen below the certified rate.

    An automatic kappa is the largest certified rate times (1 - backoff), rounded *down* to
    ``KAPPA_DIGITS`` significant digits; if the exact check fails (it should not), the back-off is
    multiplied by 10, up to three times.
    """
    if kappa is not None:
        g = make(_kappa_arg(kappa))
        return g, validate_gain(A, B, g)
    Aq, Bq = _exact_ab(A, B)
    kmax = decay_rate(_floats(Aq), _floats(Bq), _floats(K), _floats(P))
    if not kmax > 0:
        raise IllPosedError(f"P, K certify no positive decay rate (largest kappa {kmax:.6g})")
    last: IllPosedError | None = None
    for _ in range(4):
        k = _round_sig(Fraction(kmax * (1 - backoff)), tol.KAPPA_DIGITS, decimal.ROUND_FLOOR)
        g = make(k)
        try:
            return g, validate_gain(A, B, g)
        except IllPosedError as e:
            last = e
            logger.info("exact validation failed at kappa=%s, backing off: %s", k, e)
            backoff *= 10
    raise SolverError(f"could not publish a validated gain: {last}")


def _upsilon_max_logdet(Aq: Mat, Bq: Mat, kappa_d: Fraction) -> Mat:
    """The greatest element of the LMI's feasible set, exactly: (A+kI) U + U (A+kI)' = 2BB'."""
    n = len(Aq)
    Ak = _add(Aq, _eye(n, kappa_d))
    return _lyap_exact(Ak, _scale(Fraction(2), _mm(Bq, _t(Bq))))


#: LMI objectives: name -> (function giving Upsilon exactly, text for ``Gain.objective``).
_LMI_OBJECTIVES: dict[str, tuple[Callable[[Mat, Mat, Fraction], Mat], str]] = {
    "max_logdet": (_upsilon_max_logdet, ("max log det Upsilon s.t. eq:LMIGainPara (closed form: "
                                         "the greatest feasible Upsilon)")),
}


def lmi_gain(A: Any, B: Any, kappa: float | str | Fraction, *, objective: str = "max_logdet",
             scale: float | str | Fraction = 1, digits: int = tol.GAIN_DIGITS,
             margin: float = tol.LMI_KAPPA_MARGIN, name: str | None = None) -> Gain:
    r"""Gain from eq:LMIGainPara with the objective max log det :math:`\Upsilon`.

    **Objective.** The LMI
    :math:`\Upsilon A^\top + A\Upsilon - 2BB^\top \preceq -2\kappa\Upsilon`, :math:`\Upsilon\succ 0`
    is a feasibility problem; we take ``objective="max_logdet"``: maximise
    :math:`\log\det\Upsilon`. No normalisation (``Upsilon <= I``, trace bound) is needed, because
    the feasible set has a *greatest* element. With :math:`A_\kappa = A + \kappa I` the LMI reads
    :math:`A_\kappa\Upsilon + \Upsilon A_\kappa^\top \preceq 2BB^\top`. Let :math:`\Upsilon^*` solve
    :math:`A_\kappa\Upsilon^* + \Upsilon^* A_\kappa^\top = 2BB^\top`. For any feasible
    :math:`\Upsilon`, :math:`D = \Upsilon^* - \Upsilon` satisfies
    :math:`(-A_\kappa)D + D(-A_\kappa)^\top = -(2BB^\top - A_\kappa\Upsilon - \Upsilon A_\kappa^\top)
    \preceq 0`; when :math:`-A_\kappa` is Hurwitz (``A + kappa I`` anti-stable: for the chain of
    integrators all eigenvalues equal kappa > 0) this gives
    :math:`D = \int_0^\infty e^{-A_\kappa t}(\cdot)e^{-A_\kappa^\top t}dt \succeq 0`, i.e.
    :math:`\Upsilon \preceq \Upsilon^*` (twice the controllability Gramian of
    :math:`(-A_\kappa, B)`, ≻ 0 for a controllable pair). So :math:`\Upsilon^*` maximises every
    monotone objective at once (log det, trace, least eigenvalue), and :math:`P^* = \Upsilon^{*-1}`
    is the *least* feasible P in the Loewner order: the least aggressive gain and the widest
    ellipsoid shape :math:`E(P, c)` for a given level c (the level itself then comes from Z_K).
    Equivalently :math:`P^*` is the positive definite (stabilising) solution of the Riccati equation
    :math:`A_\kappa^\top P + PA_\kappa - 2PBB^\top P = 0` (CARE of :math:`(A_\kappa, B)` with Q = 0,
    R = 1/2), which is how the SDP / Riccati / closed-form routes agree (tested against an SDP).
    At :math:`P^*` the LMI holds with *equality*, so :math:`(A+BK)^\top P + P(A+BK) = -2\kappa P`
    and the decay condition eq:CLF_derivative at rate kappa holds with margin :math:`\kappa P`.

    Any :math:`t\Upsilon^*`, :math:`0 < t \le 1` (``scale``), is also feasible (P and K scale by
    1/t: a more aggressive gain).

    **Exactness.** :math:`\Upsilon^*` and :math:`P^*` are computed in exact rationals (a linear
    system in the entries of Upsilon). When every entry of P is a finite decimal of at most
    ``GAIN_EXACT_MAX_DIGITS`` digits (the case for the chain of integrators and decimal kappa), P and
    ``K = -B'P`` are published exactly and the LMI holds with equality. Otherwise the LMI is solved
    at :math:`\kappa(1+m)` (``m = margin``, times 10 per retry up to ``LMI_KAPPA_MARGIN_MAX``), P is
    rounded to ``digits`` significant digits and the rounded gain is accepted only if the LMI at
    kappa (P-form) and the decay condition hold exactly.

    Parameters
    ----------
    A, B
        Dynamics (n x n, n x 1).
    kappa
        Decay rate (> 0); a float is read as the decimal its repr spells.
    objective
        Only ``"max_logdet"``.
    scale
        t in (0, 1]: publish :math:`t\Upsilon^*`.
    digits, margin
        Rounding fallback (see above).
    name
        Default ``f"lmi_k{kappa}"``.

    Returns
    -------
    Gain
        ``kind = "lmi"``, validated exactly (decay at kappa, LMI at kappa).

    Raises
    ------
    IllPosedError
        ``A + kappa I`` not anti-stable (max log det unbounded) or (A, B) not controllable.
    """
    if objective not in _LMI_OBJECTIVES:
        raise InputError(f"objective: expected one of {sorted(_LMI_OBJECTIVES)}, found {objective!r}")
    k = _kappa_arg(kappa)
    t = _to_fraction(scale, "scale")
    if not 0 < t <= 1:
        raise IllPosedError(f"scale: expected 0 < scale <= 1, found {_fraction_str(t)}")
    Aq, Bq = _exact_ab(A, B)
    n = len(Aq)
    name = name or f"lmi_k{_fraction_str(k)}"
    digits = _digits_arg(digits)
    if not isinstance(margin, (int, float)) or not 0 < margin <= tol.LMI_KAPPA_MARGIN_MAX:
        raise InputError(f"margin: expected 0 < margin <= {tol.LMI_KAPPA_MARGIN_MAX}, "
                         f"found {margin!r}")
    if not _antistable(_add(Aq, _eye(n, k))):
        ev = np.linalg.eigvals(_floats(Aq) + float(k) * np.eye(n))
        raise IllPosedError(
            f"lmi_gain: A + kappa I must be anti-stable for max log det Upsilon to be bounded "
            f"(eigenvalue real parts {np.sort(ev.real).tolist()})")
    solve, text = _LMI_OBJECTIVES[objective]
    params: dict[str, Any] = {"kappa": _fraction_str(k), "objective": objective,
                              "scale": _fraction_str(t)}
    m_rel = Fraction(0)
    m_next = Fraction(repr(margin))
    last: str = ""
    while True:
        kd = k * (1 + m_rel)
        U = _scale(t, solve(Aq, Bq, kd))
        try:
            Pex = _inv(U)
        except IllPosedError:
            raise IllPosedError("lmi_gain: Upsilon is singular: (A, B) is not controllable") from None
        exact = all(_publishable(x, digits) == x for r in Pex for x in r)
        P = _sym_publish(Pex, digits)
        Kv = tuple(-x for x in _mm(_t(Bq), P)[0])
        Kp = tuple(_publishable(x, digits) for x in Kv)
        notes = [f"objective: {text}", "P = inv(Upsilon), K = -B'P (eq:gainPara)"]
        if m_rel == 0 and exact:
            notes.append("computed in exact rationals and published exactly; the LMI holds with "
                         "equality when scale = 1, so the decay at rate kappa has margin kappa P")
        else:
            notes.append(f"LMI solved at kappa (1 + {_fraction_str(m_rel)}), entries rounded to "
                         f"{digits} significant digits, re-validated exactly at kappa")
        g = Gain(name=name, kind="lmi", K_exact=Kp, P_exact=P, kappa_exact=k, objective=text,
                 notes=tuple(notes), params={**params, "design_margin": _fraction_str(m_rel)})
        try:
            chk = validate_gain(Aq, Bq, g)
            if chk.lmi_holds:
                logger.info("lmi gain %s: K=%s", name, [_fraction_str(x) for x in Kp])
                return g
            last = "the LMI at kappa fails after rounding"
        except IllPosedError as e:
            last = str(e)
        logger.info("lmi gain %s: rounding broke validation (%s); margin %s", name, last, m_next)
        if m_next > Fraction(repr(tol.LMI_KAPPA_MARGIN_MAX)):
            raise SolverError(f"lmi_gain: could not publish a validated gain for kappa = "
                              f"{_fraction_str(k)}: {last}")
        m_rel, m_next = m_next, m_next * 10


def _weights(Q: Any, R: Any, n: int) -> tuple[Mat, Fraction]:
    Qq = _matrix_spec(Q, n, "Q")
    Rq = _to_fraction(R.item() if isinstance(R, np.ndarray) else R, "R")
    if Rq <= 0:
        raise IllPosedError(f"R: expected > 0, found {_fraction_str(Rq)}")
    if any(Qq[i][j] != Qq[j][i] for i in range(n) for j in range(n)) or not _is_psd_exact(Qq):
        raise IllPosedError("Q: expected a symmetric positive semidefinite matrix")
    return Qq, Rq


def _care(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: float) -> tuple[np.ndarray, np.ndarray]:
    """Stabilising CARE solution X and K = -R^-1 B'X (floats), with residual and status checks."""
    Rm = np.array([[R]])
    try:
        X = scipy.linalg.solve_continuous_are(A, B, Q, Rm)
    except (np.linalg.LinAlgError, ValueError) as e:
        raise IllPosedError(f"CARE has no stabilising solution: {e}") from None
    X = (X + X.T) / 2
    K = -(B.T @ X) / R
    res = A.T @ X + X @ A - X @ B @ B.T @ X / R + Q
    if np.linalg.norm(res) > 1e-8 * (1 + np.linalg.norm(X)) or np.any(
            np.linalg.eigvals(A + B @ K).real >= 0):
        raise SolverError(f"CARE solution inaccurate (residual {np.linalg.norm(res):.3g})")
    return X, K.ravel()


def lqr_gain(A: Any, B: Any, Q: Any, R: Any, *, kappa: Any | None = None,
             digits: int = tol.GAIN_DIGITS, backoff: float = tol.DECAY_KAPPA_BACKOFF,
             name: str = "lqr") -> Gain:
    r"""Continuous-time LQR gain :math:`K = -R^{-1}B^\top X`, with P = X (the CARE solution).

    X solves :math:`A^\top X + XA - XBR^{-1}B^\top X + Q = 0` (``scipy.linalg.solve_continuous_are``),
    so :math:`(A+BK)^\top X + X(A+BK) = -(Q + K^\top RK)` and X certifies the decay rate
    :math:`\lambda_{\min}(Q + K^\top RK, X)`. K and X are rounded to ``digits`` significant digits;
    ``kappa`` (if not given) is the certified rate of the rounded pair backed off by ``backoff`` and
    rounded down to ``KAPPA_DIGITS`` digits; the result is validated exactly.

    Parameters
    ----------
    A, B
        Dynamics.
    Q
        State weight: scalar (times I), length-n list (diagonal) or n x n matrix.
    R
        Input weight (scalar > 0: single input).
    kappa
        Decay rate to publish; default automatic (see above).
    digits, backoff, name
        See above.
    """
    digits, backoff = _digits_arg(digits), _backoff_arg(backoff)
    Af, Bf = _check_ab(A, B)
    n = Af.shape[0]
    Qq, Rq = _weights(Q, R, n)
    X, K = _care(Af, Bf, _floats(Qq), float(Rq))
    P = _sym_publish(_matrix(X, "X"), digits, force_round=True)
    Kq = tuple(_round_sig(Fraction(float(x)), digits) for x in K)
    params = {"Q": [[_fraction_str(x) for x in r] for r in Qq], "R": _fraction_str(Rq)}
    notes = (("K = -R^-1 B'X, X the stabilising CARE solution (scipy), P = X; entries rounded "
              f"to {digits} significant digits and re-validated exactly"),)

    def make(k: Fraction) -> Gain:
        return Gain(name=name, kind="lqr", K_exact=Kq, P_exact=P, kappa_exact=k,
                    objective="LQR (continuous-time CARE)", notes=notes, params=params)

    g, chk = _auto_kappa(A, B, make, Kq, P, kappa, backoff)
    logger.info("lqr gain %s: K=%s kappa=%s (max %.4g)", name, K, g.kappa, chk.kappa_max)
    return g


def lyapunov_gain(A: Any, B: Any, K: Any, *, M: Any = 1, kappa: Any | None = None,
                  digits: int = tol.GAIN_DIGITS, backoff: float = tol.DECAY_KAPPA_BACKOFF,
                  name: str = "lyapunov") -> Gain:
    r"""P for a given gain K from :math:`(A+BK)^\top P + P(A+BK) + M = 0`, solved exactly.

    The published K is exactly the given one (a float read as its repr decimal). P is computed in
    exact rationals (linear system) and rounded to ``digits`` significant digits; it certifies the
    rate :math:`\lambda_{\min}(M, P)`; ``kappa`` as in :func:`lqr_gain`.

    Parameters
    ----------
    K
        Feedback (length n), e.g. the paper's ``K_lqr = -[3.2, 5.5, 4.0]``.
    M
        Positive definite right-hand side: scalar (times I), diagonal list or matrix (default I).

    Raises
    ------
    IllPosedError
        If A + BK is not Hurwitz.
    """
    digits, backoff = _digits_arg(digits), _backoff_arg(backoff)
    Aq, Bq = _exact_ab(A, B)
    n = len(Aq)
    Kq = _vector(K, "K")
    check_shape("K", (len(Kq),), (n,))
    Mq = _matrix_spec(M, n, "M")
    Acl = _add(Aq, _mm(Bq, (Kq,)))
    ev = np.linalg.eigvals(_floats(Acl))
    if not np.all(ev.real < 0):
        raise IllPosedError(f"A + BK is not Hurwitz (eigenvalues {ev.tolist()})")
    P = _sym_publish(_lyap_exact(_t(Acl), _scale(Fraction(-1), Mq)), digits)
    params = {"K": [_fraction_str(x) for x in Kq], "M": [[_fraction_str(x) for x in r] for r in Mq]}
    notes = (("P solves (A+BK)'P + P(A+BK) + M = 0 exactly, entries rounded to "
              f"{digits} significant digits and re-validated exactly"),)

    def make(k: Fraction) -> Gain:
        return Gain(name=name, kind="lyapunov", K_exact=Kq, P_exact=P, kappa_exact=k,
                    objective="Lyapunov equation for a given K", notes=notes, params=params)

    g, _ = _auto_kappa(Aq, Bq, make, Kq, P, kappa, backoff)
    return g


@dataclass(frozen=True)
class LyapunovMismatch:
    r"""How far a printed (K, P) pair is from eq:GainP_MPC / eq:MatrixM_MPC.

    P satisfies eq:GainP_MPC with K for exactly one M, :math:`M_{impl} = -((A+BK)^\top P + P(A+BK))`;
    eq:MatrixM_MPC then needs :math:`M_{impl} \succ Q + K^\top RK`.

    Attributes
    ----------
    M_implied
        :math:`M_{impl}` (floats).
    margin_min_eig
        :math:`\lambda_{\min}(M_{impl} - Q - K^\top RK)`; < 0 means *no* admissible M exists.
    admissible
        ``margin_min_eig > 0``.
    residual_norm
        Frobenius norm of :math:`(A+BK)^\top P + P(A+BK) + M` for the given ``M`` (``nan`` if none).
    """

    M_implied: np.ndarray
    margin_min_eig: float
    admissible: bool
    residual_norm: float


def lyapunov_mismatch(A: Any, B: Any, K: Any, P: Any, Q: Any, R: Any,
                      M: Any | None = None) -> LyapunovMismatch:
    """Compare a (K, P) pair with Proposition 3 (floats; a diagnostic, not a proof)."""
    Af, Bf = _check_ab(A, B)
    n = Af.shape[0]
    Kf = np.asarray(K, dtype=float).reshape(1, n)
    Pf = np.asarray(P, dtype=float)
    check_shape("P", Pf.shape, (n, n))
    Qq, Rq = _weights(Q, R, n)
    Acl = Af + Bf @ Kf
    Mi = -(Acl.T @ Pf + Pf @ Acl)
    Mi = (Mi + Mi.T) / 2
    margin = float(np.linalg.eigvalsh(Mi - _floats(Qq) - float(Rq) * Kf.T @ Kf).min())
    res = float("nan")
    if M is not None:
        Mf = np.asarray(M, dtype=float)
        res = float(np.linalg.norm(Acl.T @ Pf + Pf @ Acl + Mf))
    Mi.setflags(write=False)
    return LyapunovMismatch(M_implied=Mi, margin_min_eig=margin, admissible=margin > 0,
                            residual_norm=res)


def mpc_gain(A: Any, B: Any, Q: Any, R: Any, *, delta: Any = tol.MPC_DELTA,
             kappa: Any | None = None, digits: int = tol.GAIN_DIGITS,
             backoff: float = tol.DECAY_KAPPA_BACKOFF, reference_K: Any | None = None,
             reference_P: Any | None = None, name: str = "fmpc") -> Gain:
    r"""Terminal gain and cost of the flatness-based MPC by Proposition 3.

    1. :math:`K^*` = the LQR gain for (Q, R) (Hurwitz closed loop), rounded to ``digits`` digits;
    2. :math:`M = Q + K^{*\top}RK^* + \delta I` with ``delta > 0`` (eq:MatrixM_MPC), exactly;
    3. :math:`P^*` solves :math:`(A+BK^*)^\top P^* + P^*(A+BK^*) + M = 0` (eq:GainP_MPC) exactly
       in rationals for the published :math:`K^*`, then rounded to ``digits`` digits;
    4. kappa: the rate :math:`P^*` certifies for :math:`A+BK^*`, the least generalised eigenvalue of
       :math:`(M, P^*)` (computed on the rounded pair), backed off and rounded down (or given).

    The result carries the stage cost (Q, R), so :func:`validate_gain` also checks Proposition 3 b),
    :math:`(A+BK)^\top P + P(A+BK) + Q + K^\top RK \preceq 0`, exactly (margin :math:`\delta I`).
    As delta -> 0, :math:`P^*` tends to the Riccati solution X; ``notes`` gives the distance.

    ``reference_K``, ``reference_P`` (e.g. the paper's printed :math:`K^*, P^*`) are compared with
    :func:`lyapunov_mismatch` and the outcome is written to ``notes``; they are never used.
    """
    digits, backoff = _digits_arg(digits), _backoff_arg(backoff)
    Af, Bf = _check_ab(A, B)
    n = Af.shape[0]
    Qq, Rq = _weights(Q, R, n)
    dq = _to_fraction(delta, "delta")
    if dq <= 0:
        raise IllPosedError(f"delta: expected > 0, found {_fraction_str(dq)}")
    Aq, Bq = _exact_ab(A, B)
    X, Kf = _care(Af, Bf, _floats(Qq), float(Rq))
    Kq = tuple(_round_sig(Fraction(float(x)), digits) for x in Kf)
    Kr: Mat = (Kq,)
    Mq = _add(Qq, _scale(Rq, _mm(_t(Kr), Kr)), _eye(n, dq))
    Acl = _add(Aq, _mm(Bq, Kr))
    P = _sym_publish(_lyap_exact(_t(Acl), _scale(Fraction(-1), Mq)), digits)
    Pf = _floats(P)
    notes = [
        f"K* = LQR gain (CARE) for Q, R = {_fraction_str(Rq)}, rounded to {digits} significant digits",
        (f"P* computed by eq:GainP_MPC exactly with M = Q + K*'RK* + delta I, delta = "
         f"{_fraction_str(dq)}, then rounded to {digits} significant digits; decay and "
         "terminal-cost inequality re-validated exactly"),
        f"||P* - X||_F = {np.linalg.norm(Pf - X):.4g} (X the Riccati solution, the delta -> 0 limit)",
    ]
    params: dict[str, Any] = {"Q": [[_fraction_str(x) for x in r] for r in Qq],
                              "R": _fraction_str(Rq), "delta": _fraction_str(dq)}
    if reference_P is not None:
        Kref = _floats(_vector(reference_K, "reference_K")) if reference_K is not None else _floats(Kq)
        Pref = _floats(_matrix(reference_P, "reference_P"))
        check_shape("reference_P", Pref.shape, (n, n))
        mm_ref = lyapunov_mismatch(Af, Bf, Kref, Pref, _floats(Qq), float(Rq), M=_floats(Mq))
        mm_our = lyapunov_mismatch(Af, Bf, _floats(Kq), Pref, _floats(Qq), float(Rq), M=_floats(Mq))
        verdict = "satisfies" if mm_ref.admissible else "does not satisfy"
        notes += [
            (f"the reference P* {verdict} eq:GainP_MPC with the reference K* for any "
             f"M > Q + K'RK: least eigenvalue of M_implied - Q - K'RK = "
             f"{mm_ref.margin_min_eig:.6g}" + ("" if mm_ref.admissible else " < 0")),
            ("residual of eq:GainP_MPC with the reference P*, our K* and M: "
             f"||(A+BK*)'P + P(A+BK*) + M||_F = {mm_our.residual_norm:.6g}"),
            f"||P*_reference - P*||_F = {np.linalg.norm(Pref - Pf):.6g}"
            + (f", ||K*_reference - K*||_inf = {np.abs(Kref - _floats(Kq)).max():.3g}"
               if reference_K is not None else ""),
            "we use P* computed by the stated procedure, not the reference",
        ]
        params["reference_margin_min_eig"] = repr(mm_ref.margin_min_eig)
        params["reference_admissible"] = mm_ref.admissible

    def make(k: Fraction) -> Gain:
        return Gain(name=name, kind="mpc", K_exact=Kq, P_exact=P, kappa_exact=k,
                    objective="Proposition 3: K* = LQR, P* from eq:GainP_MPC",
                    notes=tuple(notes), params=params, stage_cost=(Qq, Rq))

    g, chk = _auto_kappa(Aq, Bq, make, Kq, P, kappa, backoff)
    logger.info("mpc gain %s: K*=%s kappa=%s (max %.4g)", name, Kf, g.kappa, chk.kappa_max)
    return g


# ================================================================================================
# Presets (gains.toml)
# ================================================================================================


def _matrix_spec(x: Any, n: int, name: str) -> Mat:
    """A matrix given as a scalar (times I), a length-n list (diagonal) or an n x n nested list."""
    if isinstance(x, np.ndarray):
        x = x.item() if x.ndim == 0 else x.tolist()
    if isinstance(x, (list, tuple)):
        if len(x) and all(not isinstance(e, (list, tuple)) for e in x):
            d = _vector(x, name)
            check_shape(name, (len(d),), (n,))
            return tuple(tuple(d[i] if i == j else Fraction(0) for j in range(n)) for i in range(n))
        Mq = _matrix(x, name)
        check_shape(name, (len(Mq), len(Mq[0])), (n, n))
        return Mq
    return _eye(n, _to_fraction(x, name))


_COMMON_KEYS = {"kind", "source", "notes", "digits"}
_SPEC_KEYS: dict[str, set[str]] = {
    "preset": {"P", "K", "kappa"},
    "lmi": {"kappa", "objective", "scale"},
    "lqr": {"Q", "R", "kappa"},
    "lyapunov": {"K", "M", "kappa"},
    "mpc": {"Q", "R", "delta", "kappa", "reference_K", "reference_P"},
}
_REQUIRED: dict[str, set[str]] = {
    "preset": {"P", "kappa"}, "lmi": {"kappa"}, "lqr": {"Q", "R"}, "lyapunov": {"K"},
    "mpc": {"Q", "R"},
}


def _preset(spec: Mapping[str, Any], name: str, A: Any, B: Any, digits: int) -> Gain:
    _, Bq = _exact_ab(A, B)
    P = _matrix(spec["P"], f"gain '{name}': P")
    if "K" in spec:
        K = _vector(spec["K"], f"gain '{name}': K")
        how = "K as given"
    else:
        if len(P) != len(Bq):
            check_shape(f"gain '{name}': P", (len(P), len(P[0])), (len(Bq), len(Bq)))
        K = tuple(-x for x in _mm(_t(Bq), P)[0])
        how = "K = -B'P computed exactly from P (eq:gainPara)"
    return Gain(name=name, kind="preset", K_exact=K, P_exact=P,
                kappa_exact=_to_fraction(spec["kappa"], f"gain '{name}': kappa"),
                objective="explicit preset", notes=(how,))


_BUILDERS: dict[str, Callable[[Mapping[str, Any], str, Any, Any, int], Gain]] = {
    "preset": _preset,
    "lmi": lambda s, nm, A, B, d: lmi_gain(A, B, s["kappa"], objective=s.get("objective", "max_logdet"),
                                          scale=s.get("scale", 1), digits=d, name=nm),
    "lqr": lambda s, nm, A, B, d: lqr_gain(A, B, s["Q"], s["R"], kappa=s.get("kappa"), digits=d,
                                          name=nm),
    "lyapunov": lambda s, nm, A, B, d: lyapunov_gain(A, B, s["K"], M=s.get("M", 1),
                                                    kappa=s.get("kappa"), digits=d, name=nm),
    "mpc": lambda s, nm, A, B, d: mpc_gain(A, B, s["Q"], s["R"], delta=s.get("delta", tol.MPC_DELTA),
                                          kappa=s.get("kappa"), digits=d,
                                          reference_K=s.get("reference_K"),
                                          reference_P=s.get("reference_P"), name=nm),
}


def _jsonable(x: Any) -> Any:
    if isinstance(x, Decimal):
        return _fraction_str(Fraction(x))
    if isinstance(x, (list, tuple)):
        return [_jsonable(e) for e in x]
    if isinstance(x, Mapping):
        return {k: _jsonable(v) for k, v in x.items()}
    return x


def gain_from_spec(spec: Mapping[str, Any], name: str, A: Any, B: Any) -> Gain:
    """Build and exactly validate one preset from its table (see :func:`load_gain` for the schema).

    Raises
    ------
    InputError
        Unknown kind or keys, missing keys, malformed numbers.
    IllPosedError
        The gain fails exact validation.
    """
    if not isinstance(spec, Mapping):
        raise InputError(f"gain '{name}': expected a table, found {type(spec).__name__}")
    kind = spec.get("kind")
    if kind not in _SPEC_KEYS:
        raise InputError(f"gain '{name}': kind: expected one of {', '.join(_SPEC_KEYS)}, "
                         f"found {kind!r}")
    allowed = _COMMON_KEYS | _SPEC_KEYS[kind]
    unknown = set(spec) - allowed
    if unknown:
        raise InputError(f"gain '{name}': unknown keys {sorted(unknown)} for kind {kind!r} "
                         f"(allowed: {sorted(allowed)})")
    missing = _REQUIRED[kind] - set(spec)
    if missing:
        raise InputError(f"gain '{name}': missing keys {sorted(missing)} for kind {kind!r}")
    digits = spec.get("digits", tol.GAIN_DIGITS)
    if isinstance(digits, bool) or not isinstance(digits, int) or digits < 1:
        raise InputError(f"gain '{name}': digits: expected a positive integer, found {digits!r}")
    g = _BUILDERS[kind](spec, name, A, B, digits)
    validate_gain(A, B, g)  # builders validate already; presets are validated here
    extra = tuple(str(s) for s in ([spec["notes"]] if isinstance(spec.get("notes"), str)
                                   else spec.get("notes", ())))
    params = {**g.params, "recipe": _jsonable({k: v for k, v in spec.items() if k != "notes"})}
    return Gain(name=g.name, kind=g.kind, K_exact=g.K_exact, P_exact=g.P_exact,
                kappa_exact=g.kappa_exact, objective=g.objective, notes=g.notes + extra,
                params=params, stage_cost=g.stage_cost)


def _read_gains_file(folder: Path | str) -> tuple[Path, str | None, dict[str, Any]]:
    from verify.model.spec import read_toml

    path = Path(folder) / "gains.toml"
    if not path.exists():
        raise InputError(f"{path}: no gains file")
    data = read_toml(path, str(path))  # one-line InputError for a directory, bad UTF-8, bad TOML...
    unknown = set(data) - {"default", "gains"}
    if unknown:
        raise InputError(f"{path}: unknown top-level keys {sorted(unknown)} (allowed: default, gains)")
    gains = data.get("gains", {})
    if not isinstance(gains, dict) or not gains:
        raise InputError(f"{path}: gains: expected a non-empty table of presets")
    default = data.get("default")
    if default is not None and default not in gains:
        raise InputError(f"{path}: default: {default!r} is not a preset (available: "
                         f"{', '.join(gains)})")
    return path, default, gains


def list_gains(folder: Path | str) -> list[str]:
    """Names of the presets in ``folder/gains.toml``, in file order."""
    return list(_read_gains_file(folder)[2])


def default_gain_name(folder: Path | str) -> str:
    """The preset named by the file's ``default`` key (else the first preset)."""
    _, default, gains = _read_gains_file(folder)
    return default if default is not None else next(iter(gains))


def load_gain(folder: Path | str, name: str | None, A: Any, B: Any) -> Gain:
    r"""Load, compute if a recipe, and exactly validate the preset ``name`` of ``folder/gains.toml``.

    Schema of ``gains.toml``::

        default = "paper_clf"            # optional; the preset used when no name is given

        [gains.NAME]                     # one table per preset; quote names with dots:
        kind = "preset"                  #   [gains."lmi_k0.1"]
        P = [[0.214, 0.307, 0.394], ...] # explicit numbers, used exactly as spelled
        K = [-0.394, -0.797, -1.290]     # optional: omitted -> K = -B'P exactly
        kappa = 0.01

        [gains.NAME]
        kind = "lmi"                     # recipe computed at load: lmi_gain
        kappa = 0.1                      # + optional objective = "max_logdet", scale = 1

        kind = "lqr"                     # lqr_gain:      Q, R (+ kappa)
        kind = "lyapunov"                # lyapunov_gain: K (+ M = 1, kappa)
        kind = "mpc"                     # mpc_gain:      Q, R (+ delta, kappa,
                                         #   reference_K, reference_P: compared, never used)

    Common optional keys: ``source`` (where the numbers come from), ``notes`` (string or list),
    ``digits`` (significant digits of rounded entries). Numbers are TOML numbers, read as the exact
    decimals they spell (never through binary floats), or strings (decimal or ``"p/q"``). Matrices
    ``Q``, ``M``: a scalar (times I), a list (diagonal) or a nested list. Unknown keys are errors.

    Parameters
    ----------
    folder
        Model folder holding ``gains.toml``.
    name
        Preset name; ``None`` for the file's default.
    A, B
        The model's flat dynamics.

    Raises
    ------
    InputError
        Missing/malformed file, unknown preset (the message lists the available ones), bad keys.
    IllPosedError
        The preset fails exact validation (message names file, preset and field).
    """
    path, default, gains = _read_gains_file(folder)
    if name is None:
        name = default if default is not None else next(iter(gains))
    if name not in gains:
        raise InputError(f"{path}: unknown gain {name!r} (available: {', '.join(gains)})")
    try:
        g = gain_from_spec(gains[name], name, A, B)
    except IllPosedError as e:
        raise type(e)(f"{path}: {e}") from None
    except InputError as e:
        raise type(e)(f"{path}: {e}") from None
    return g
