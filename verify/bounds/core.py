r"""Per-neuron pre-activation bounds of a ReLU network over an input box.

These bounds become the big-M constants of the MILP encoding (:mod:`verify.encoding.bigm`), so
every bound returned here is a valid bound of the true pre-activation over the box, rounded
outward. A bound that is too tight is unsound (it cuts feasible points off the MILP); a bound
that is too loose only makes the MILP slower.

Three levels, each enclosed by the previous one:

* :func:`interval_bounds` -- interval arithmetic, layer by layer. Exact for the first layer up to
  an explicit floating-point error bound (the standard ``gamma_n`` bound of a dot product, applied
  outward), looser from the second layer on.
* :func:`lp_tightened_bounds` -- for layers 2, 3, ... and the output: minimise and maximise each
  pre-activation over the LP relaxation of the big-M encoding of all previous layers (whose
  projection is the triangle relaxation; an LP per bound, solved by
  :class:`verify.solvers.highs.HighsLP`). The bound kept is not the LP's primal value but a bound
  re-derived from the LP's duals by weak duality with rounding-error control
  (:func:`safe_lp_bound`, after Neumaier and Shcherbina 2004), minus ``pad``; any dual vector gives
  a valid bound, so a solver tolerance cannot make it unsound. An LP that is not solved to
  optimality keeps the previous bound. With ``split_budget > 1`` each bound is improved by a small
  best-first LP branch-and-bound over earlier neurons' phases (every leaf bounded the same safe
  way; a leaf is dropped as infeasible only with a checked Farkas ray). Optionally, unstable
  neurons are then tightened by a MILP with a time/node budget (the MIP dual bound, padded:
  valid also on a time limit, but a floating-point value, hence ``MILP_BOUND_PAD``).

Stable neurons (``lower >= stable_tol``: always active; ``upper <= -stable_tol``: always inactive)
need no binary in the MILP.

This module is pure numpy; the LP and MILP solvers are imported lazily from :mod:`verify.solvers` and :mod:`verify.encoding`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Literal, Protocol

import numpy as np
import scipy.sparse as sp

from verify.numeric import tolerances as tol
from verify.errors import DimensionError, InputError
from verify.network.core import ReluNetwork

logger = logging.getLogger(__name__)

__all__ = [
    "NeuronBounds",
    "check_box",
    "interval_bounds",
    "lp_tightened_bounds",
    "safe_lp_bound",
]

_U = 2.0**-53  # unit roundoff of binary64
_TINY = 2.0**-1022  # covers underflow in the error bounds


def _gamma(n: int) -> float:
    """An upper bound of ``gamma_n = n u / (1 - n u)``, doubled as a margin."""
    nu = (n + 2) * _U
    return 2.0 * nu / (1.0 - nu)


def _readonly(a: Any, dtype: type = float) -> np.ndarray:
    arr: np.ndarray = np.array(a, dtype=dtype, copy=True)
    arr.setflags(write=False)
    return arr


# ------------------------------------------------------------------------------------------------
# Validation
# ------------------------------------------------------------------------------------------------
def check_box(net: ReluNetwork, lower: Any, upper: Any) -> tuple[np.ndarray, np.ndarray]:
    """Validate an input box for ``net``: two finite vectors of length ``net.n_inputs``, lower <= upper.

    Returns
    -------
    (lower, upper) as float arrays.

    Raises
    ------
    DimensionError
        Wrong length or shape.
    InputError
        NaN or infinite entries, or ``lower > upper`` somewhere.
    """
    out = []
    for name, v in (("lower", lower), ("upper", upper)):
        try:
            a = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"{name}: expected {net.n_inputs} numbers, found {v!r}") from None
        if a.shape != (net.n_inputs,):
            raise DimensionError(
                f"{name}: expected {net.n_inputs} entries ({', '.join(net.inputs)}), "
                f"found shape {'x'.join(map(str, a.shape)) or 'scalar'}"
            )
        if not np.all(np.isfinite(a)):
            raise InputError(f"{name}: expected finite numbers, found {a.tolist()}")
        out.append(a)
    lo, hi = out
    bad = np.nonzero(lo > hi)[0]
    if bad.size:
        i = int(bad[0])
        raise InputError(f"lower: exceeds upper at {net.inputs[i]} ({lo[i]} > {hi[i]})")
    return lo, hi


def _check_nonneg(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0 or math.isinf(value):
        raise InputError(f"{name}: expected a finite number >= 0, found {value!r}")
    return float(value)


def _check_limit(name: str, value: float | None) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        raise InputError(f"{name}: expected a positive number or None, found {value!r}")
    return float(value)


# ------------------------------------------------------------------------------------------------
# The result
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class NeuronBounds:
    """Valid pre-activation bounds of every hidden neuron (and the output) over an input box.

    Attributes
    ----------
    input_lower, input_upper
        The box.
    lower, upper
        One array per hidden layer: bounds of the pre-activation ``W_k h_{k-1} + b_k``.
    output_lower, output_upper
        Bounds of the network output over the box.
    method
        ``'interval'``, ``'lp'`` or ``'milp'`` (the strongest method that was applied).
    stable_tol
        Margin of the stability test (``tolerances.STABLE_TOL``).
    """

    input_lower: np.ndarray
    input_upper: np.ndarray
    lower: tuple[np.ndarray, ...]
    upper: tuple[np.ndarray, ...]
    output_lower: float
    output_upper: float
    method: str = "interval"
    stable_tol: float = tol.STABLE_TOL

    def __post_init__(self) -> None:
        object.__setattr__(self, "input_lower", _readonly(self.input_lower))
        object.__setattr__(self, "input_upper", _readonly(self.input_upper))
        object.__setattr__(self, "lower", tuple(_readonly(a) for a in self.lower))
        object.__setattr__(self, "upper", tuple(_readonly(a) for a in self.upper))
        object.__setattr__(self, "output_lower", float(self.output_lower))
        object.__setattr__(self, "output_upper", float(self.output_upper))
        if self.input_lower.shape != self.input_upper.shape or self.input_lower.ndim != 1:
            raise DimensionError("input_lower: expected a vector of the same length as input_upper")
        if len(self.lower) != len(self.upper):
            raise DimensionError(
                f"lower: expected as many layers as upper ({len(self.upper)}), found {len(self.lower)}"
            )
        for k, (lo, hi) in enumerate(zip(self.lower, self.upper)):
            if lo.ndim != 1 or lo.shape != hi.shape:
                raise DimensionError(f"lower[{k}]: expected a vector of the shape of upper[{k}] {hi.shape}")
            if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
                raise InputError(f"lower[{k}]: bounds must be finite (big-M values are never placeholders)")
            if np.any(lo > hi):
                raise InputError(f"lower[{k}]: exceeds upper[{k}]")
        if not (math.isfinite(self.output_lower) and math.isfinite(self.output_upper)):
            raise InputError("output_lower: bounds must be finite")
        if self.output_lower > self.output_upper:
            raise InputError("output_lower: exceeds output_upper")
        if self.method not in ("interval", "lp", "milp"):
            raise InputError(f"method: expected 'interval', 'lp' or 'milp', found {self.method!r}")

    # -- derived ---------------------------------------------------------------------------------
    @property
    def hidden_sizes(self) -> tuple[int, ...]:
        return tuple(a.size for a in self.lower)

    @property
    def stable_active(self) -> tuple[np.ndarray, ...]:
        """Per layer, neurons proven active over the box (pre-activation >= 0): ``z = \\hat z``."""
        return tuple(_readonly(lo >= self.stable_tol, bool) for lo in self.lower)

    @property
    def stable_inactive(self) -> tuple[np.ndarray, ...]:
        """Per layer, neurons proven inactive over the box (pre-activation <= 0): ``z = 0``."""
        return tuple(_readonly(hi <= -self.stable_tol, bool) for hi in self.upper)

    @property
    def unstable(self) -> tuple[np.ndarray, ...]:
        """Per layer, neurons that need a binary."""
        return tuple(
            _readonly(~(a | i), bool) for a, i in zip(self.stable_active, self.stable_inactive)
        )

    @property
    def n_unstable(self) -> int:
        return int(sum(int(u.sum()) for u in self.unstable))

    def post_activation_bounds(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of ``relu`` of layer ``k``'s pre-activations (0 for stable inactive neurons)."""
        lo, hi = np.maximum(self.lower[k], 0.0), np.maximum(self.upper[k], 0.0)
        off = self.stable_inactive[k]
        return np.where(off, 0.0, lo), np.where(off, 0.0, hi)

    def check_network(self, net: ReluNetwork) -> None:
        """Raise :class:`DimensionError` unless these bounds have the shapes of ``net``."""
        if self.input_lower.size != net.n_inputs:
            raise DimensionError(
                f"bounds: expected {net.n_inputs} inputs, found {self.input_lower.size}"
            )
        if self.hidden_sizes != net.hidden_sizes:
            raise DimensionError(
                f"bounds: expected hidden sizes {net.hidden_sizes}, found {self.hidden_sizes}"
            )

    def widths(self) -> np.ndarray:
        """All hidden pre-activation widths ``upper - lower``, concatenated."""
        return np.concatenate([hi - lo for lo, hi in zip(self.lower, self.upper)])

    # -- serialisation ---------------------------------------------------------------------------
    def __eq__(self, other: object) -> bool:
        return isinstance(other, NeuronBounds) and self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]

    def to_dict(self) -> dict[str, Any]:
        return {
            "input_lower": self.input_lower.tolist(),
            "input_upper": self.input_upper.tolist(),
            "lower": [a.tolist() for a in self.lower],
            "upper": [a.tolist() for a in self.upper],
            "output_lower": self.output_lower,
            "output_upper": self.output_upper,
            "method": self.method,
            "stable_tol": self.stable_tol,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> NeuronBounds:
        for key in ("input_lower", "input_upper", "lower", "upper", "output_lower", "output_upper"):
            if key not in d:
                raise InputError(f"bounds: missing key '{key}'")
        return cls(
            input_lower=np.asarray(d["input_lower"], dtype=float),
            input_upper=np.asarray(d["input_upper"], dtype=float),
            lower=tuple(np.asarray(a, dtype=float) for a in d["lower"]),
            upper=tuple(np.asarray(a, dtype=float) for a in d["upper"]),
            output_lower=d["output_lower"],
            output_upper=d["output_upper"],
            method=d.get("method", "interval"),
            stable_tol=d.get("stable_tol", tol.STABLE_TOL),
        )


# ------------------------------------------------------------------------------------------------
# Interval arithmetic with outward rounding
# ------------------------------------------------------------------------------------------------
def _affine_interval(
    W: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Enclosure of ``{W h + b : lo <= h <= hi}``, rounded outward.

    The floating-point sums are off by at most ``gamma_{n+1} (|W| max(|lo|, |hi|) + |b|)`` in any
    summation order (FMA only helps); that amount, doubled, is subtracted/added, then one more
    ``nextafter`` outward.
    """
    Wp, Wm = np.maximum(W, 0.0), np.minimum(W, 0.0)
    zl = Wp @ lo + Wm @ hi + b
    zu = Wp @ hi + Wm @ lo + b
    mag = np.abs(W) @ np.maximum(np.abs(lo), np.abs(hi)) + np.abs(b)
    err = _gamma(W.shape[1] + 1) * mag + (W.shape[1] + 2) * _TINY
    zl = np.nextafter(zl - err, -np.inf)
    zu = np.nextafter(zu + err, np.inf)
    return zl, zu


def _propagate(
    net: ReluNetwork,
    lo: np.ndarray,
    hi: np.ndarray,
    lowers: list[np.ndarray],
    uppers: list[np.ndarray],
    start: int,
) -> tuple[float, float]:
    """Interval-propagate from layer ``start`` on, intersecting with any bounds already present.

    ``lowers``/``uppers`` are updated in place (entries ``start..``); returns the output bounds.
    """
    L = len(net.weights)
    if start == 0:
        hl, hu = lo, hi
    else:
        hl, hu = np.maximum(lowers[start - 1], 0.0), np.maximum(uppers[start - 1], 0.0)
    for k in range(start, L):
        zl, zu = _affine_interval(net.weights[k], net.biases[k], hl, hu)
        if k == L - 1:
            return float(zl[0]), float(zu[0])
        if k < len(lowers):
            zl, zu = np.maximum(zl, lowers[k]), np.minimum(zu, uppers[k])
            lowers[k], uppers[k] = zl, zu
        else:
            lowers.append(zl)
            uppers.append(zu)
        hl, hu = np.maximum(zl, 0.0), np.maximum(zu, 0.0)
    raise AssertionError("unreachable")  # pragma: no cover


def interval_bounds(net: ReluNetwork, lower: Any, upper: Any, *, stable_tol: float = tol.STABLE_TOL) -> NeuronBounds:
    """Interval bounds of every pre-activation over the box ``[lower, upper]``, rounded outward.

    For the first layer the result is the exact range ``[min, max]`` of ``w_j x + b_j`` over the
    box, widened only by a rigorous floating-point error bound (a few ulps).

    Parameters
    ----------
    net
        The network.
    lower, upper
        The input box (``net.n_inputs`` finite numbers each, ``lower <= upper``).
    stable_tol
        Margin of the stability test (see :class:`NeuronBounds`).

    Returns
    -------
    NeuronBounds
        With ``method='interval'``.
    """
    lo, hi = check_box(net, lower, upper)
    stable_tol = _check_nonneg("stable_tol", stable_tol)
    lowers: list[np.ndarray] = []
    uppers: list[np.ndarray] = []
    ol, ou = _propagate(net, lo, hi, lowers, uppers, 0)
    return NeuronBounds(lo, hi, tuple(lowers), tuple(uppers), ol, ou, "interval", stable_tol)


# ------------------------------------------------------------------------------------------------
# Safe LP bounds from duals
# ------------------------------------------------------------------------------------------------
def safe_lp_bound(
    cost: np.ndarray,
    A: Any,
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
    r_err = _gamma(nnz_col + 1) * (np.abs(c) + abs(AT) @ np.abs(y)) + (nnz_col + 2) * _TINY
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
    err = _gamma(terms.size + 2) * float(np.sum(np.abs(terms))) + (terms.size + 2) * _TINY
    # the products r*xl and y*rl are each rounded once (relative u): covered by gamma of the sum
    return float(np.nextafter(total - err, -np.inf))


# ------------------------------------------------------------------------------------------------
# The LP relaxation of the big-M encoding (its projection is the triangle relaxation)
# ------------------------------------------------------------------------------------------------
@dataclass
class _Relaxation:
    r"""LP data of the big-M encoding of hidden layers ``0..n_layers-1`` with :math:`\delta \in [0, 1]`.

    Columns: ``x``; per layer ``\hat z`` (every neuron), and ``z``, ``\delta`` (unstable neurons).
    For one neuron with :math:`l < 0 < u`, the projection of the big-M LP onto
    :math:`(\hat z, z)` is the triangle :math:`z \ge 0, z \ge \hat z, z \le u (\hat z - l)/(u - l)`,
    so the LP is exactly the triangle relaxation; its advantage is that fixing the column
    :math:`\delta_j` to 0 or 1 splits on the neuron's phase (exactly, with no new rows).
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


def _bigm_relaxation(net: ReluNetwork, b: NeuronBounds, n_layers: int) -> _Relaxation:
    r"""Rows: :math:`\hat z_k - W_k h_{k-1} = b_k`; for an unstable neuron
    :math:`z - \hat z \ge 0`, :math:`z - \hat z - l \delta \le -l`, :math:`z - u \delta \le 0`;
    column bounds :math:`x \in` box, :math:`\hat z \in [l, u]`, :math:`z \in [0, \max(u, 0)]`,
    :math:`\delta \in [0, 1]`. Stable active neurons pass :math:`\hat z` on, stable inactive
    neurons pass nothing (0). All data are the exact doubles of the network and the bounds."""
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
    return _Relaxation(
        A, np.array(rl), np.array(ru), np.array(cl), np.array(cu), h_cols, zhat_cols,
        np.array(z_cols, dtype=int), np.array(zhat_of_z, dtype=int), np.array(delta_cols, dtype=int),
    )


class LPSolver(Protocol):
    """What :func:`lp_tightened_bounds` needs from an LP solver (see :class:`verify.solvers.highs.HighsLP`)."""

    def solve(
        self,
        cost: np.ndarray,
        *,
        sense: Literal["min", "max"] = "min",
        col_lower: np.ndarray | None = None,
        col_upper: np.ndarray | None = None,
    ) -> Any: ...


LPFactory = Callable[..., LPSolver]


def _default_lp_factory(*args: Any, **kwargs: Any) -> LPSolver:
    from verify.solvers.highs import HighsLP

    return HighsLP(*args, **kwargs)


def _infeasible_proven(rel: _Relaxation, cl: np.ndarray, cu: np.ndarray, ray: np.ndarray | None) -> bool:
    """True only if ``ray`` (either sign) is a Farkas certificate, checked with rounding control:
    a lower bound > 0 of ``min 0'x`` over the LP."""
    if ray is None or ray.shape != rel.row_lower.shape:
        return False
    zero = np.zeros(rel.A.shape[1])
    for y in (ray, -ray):
        if safe_lp_bound(zero, rel.A, rel.row_lower, rel.row_upper, cl, cu, y) > 0.0:
            return True
    return False


def _split_bound(
    lp: LPSolver,
    rel: _Relaxation,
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
    bound is valid for the MILP, hence for the network. Returns ``None`` if the root LP fails.
    """
    c = cost if sense == "min" else -cost
    off = offset if sense == "min" else -offset

    def leaf(cl: np.ndarray, cu: np.ndarray, parent_dual: np.ndarray | None) -> tuple[float, np.ndarray | None, np.ndarray | None]:
        res = lp.solve(cost, sense=sense, col_lower=cl, col_upper=cu)
        status = getattr(res, "status", None)
        y = getattr(res, "row_dual", None)
        if status == "optimal" and y is not None:
            return safe_lp_bound(c, rel.A, rel.row_lower, rel.row_upper, cl, cu, y, offset=off), res.x, y
        if status == "infeasible" and _infeasible_proven(rel, cl, cu, getattr(res, "farkas", None)):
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
    import heapq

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
    lower: Any,
    upper: Any,
    *,
    initial: NeuronBounds | None = None,
    pad: float = tol.BIGM_PAD,
    split_budget: int = 1,
    lp_time_limit: float | None = None,
    milp_time_limit: float | None = None,
    milp_node_limit: int | None = None,
    milp_pad: float = tol.MILP_BOUND_PAD,
    stable_tol: float = tol.STABLE_TOL,
    feasibility_tol: float = tol.LP_FEASIBILITY_TOL,
    lp_factory: LPFactory | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> NeuronBounds:
    r"""Bounds tightened by LP over the triangle relaxation of the previous layers (and optionally MILP).

    Layer by layer from the second hidden layer to the output: for each neuron whose bounds
    matter (stable inactive neurons are skipped), minimise and maximise its pre-activation over
    the LP relaxation of the big-M encoding of all previous layers (whose projection is the
    triangle relaxation), with the previous layers' bounds already tightened. Each bound is
    re-derived from the LP duals (:func:`safe_lp_bound`), widened by ``pad`` and intersected with
    the previous bound; after each layer the interval bounds of the later layers are recomputed
    from the tightened ones and intersected too.

    Parameters
    ----------
    net
        The network.
    lower, upper
        The input box.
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
    milp_time_limit, milp_node_limit
        If either is given, each neuron still unstable after the LP pass is then tightened by
        two MILPs over the big-M encoding of the previous layers, with this budget each; the MIP
        dual bound (valid also on a limit) is padded by ``milp_pad * (1 + |bound|)``.
    milp_pad
        Relative and absolute padding of MILP bounds (``tolerances.MILP_BOUND_PAD``).
    stable_tol
        Margin of the stability test.
    feasibility_tol
        LP feasibility tolerance (affects tightness only: the bound is re-derived from the duals).
    lp_factory
        ``lp_factory(A, row_lower, row_upper, col_lower, col_upper, time_limit=..., feasibility_tol=...)``
        returning an object with ``solve(cost, sense=..., col_lower=..., col_upper=...) -> result``
        (``status``, ``value``, ``x``, ``row_dual``); default :class:`verify.solvers.highs.HighsLP`.
        For tests and other solvers.
    progress
        Called as ``progress(done, total)`` after each neuron.

    Returns
    -------
    NeuronBounds
        With ``method='lp'`` (``'milp'`` if MILP tightening ran), enclosed by ``initial``.
    """
    lo, hi = check_box(net, lower, upper)
    pad = _check_nonneg("pad", pad)
    milp_pad = _check_nonneg("milp_pad", milp_pad)
    stable_tol = _check_nonneg("stable_tol", stable_tol)
    feasibility_tol = _check_nonneg("feasibility_tol", feasibility_tol)
    lp_time_limit = _check_limit("lp_time_limit", lp_time_limit)
    milp_time_limit = _check_limit("milp_time_limit", milp_time_limit)
    for name, val in (("split_budget", split_budget), ("milp_node_limit", milp_node_limit)):
        if val is None and name == "milp_node_limit":
            continue
        if isinstance(val, bool) or not isinstance(val, int) or val < 1:
            raise InputError(f"{name}: expected a positive integer, found {val!r}")
    if initial is None:
        initial = interval_bounds(net, lo, hi, stable_tol=stable_tol)
    else:
        if not isinstance(initial, NeuronBounds):
            raise InputError(f"initial: expected NeuronBounds, found {type(initial).__name__}")
        initial.check_network(net)
        if not (np.array_equal(initial.input_lower, lo) and np.array_equal(initial.input_upper, hi)):
            raise InputError("initial: bounds were computed for another box")
    factory = lp_factory if lp_factory is not None else _default_lp_factory
    use_milp = milp_time_limit is not None or milp_node_limit is not None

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
        rel = _bigm_relaxation(net, b, k)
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
                lb = _split_bound(lp, rel, cost, float(bias[j]), "min", split_budget)
                if lb is not None:
                    new_lo[j] = max(new_lo[j], float(np.nextafter(lb - pad, -np.inf)))
                ub = _split_bound(lp, rel, cost, float(bias[j]), "max", split_budget)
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
            out_lo, out_hi = _intersect_propagate(net, lo, hi, lowers, uppers, k + 1, out_lo, out_hi)
        logger.debug("layer %d tightened by LP", k)

    result = current()
    if use_milp:
        result = _milp_tighten(net, result, time_limit=milp_time_limit, node_limit=milp_node_limit, pad=milp_pad)
    return result


def _intersect_propagate(
    net: ReluNetwork,
    lo: np.ndarray,
    hi: np.ndarray,
    lowers: list[np.ndarray],
    uppers: list[np.ndarray],
    start: int,
    out_lo: float,
    out_hi: float,
) -> tuple[float, float]:
    ol, ou = _propagate(net, lo, hi, lowers, uppers, start)
    return max(out_lo, ol), min(out_hi, ou)


def _milp_tighten(
    net: ReluNetwork,
    b: NeuronBounds,
    *,
    time_limit: float | None,
    node_limit: int | None,
    pad: float,
) -> NeuronBounds:
    """Tighten each unstable neuron of layers >= 2 (and the output) by MILP over the previous layers."""
    from verify.encoding.extremes import neuron_extreme  # lazy: Pyomo only when asked for

    lowers = [np.array(a) for a in b.lower]
    uppers = [np.array(a) for a in b.upper]
    out_lo, out_hi = b.output_lower, b.output_upper
    L = len(net.weights)
    lo, hi = b.input_lower, b.input_upper
    for k in range(1, L):
        cur = NeuronBounds(lo, hi, tuple(lowers), tuple(uppers), out_lo, out_hi, "milp", b.stable_tol)
        todo = [0] if k == L - 1 else [int(j) for j in np.nonzero(cur.unstable[k])[0]]
        for j in todo:
            for sense in ("min", "max"):
                res = neuron_extreme(net, cur, k, j, sense=sense, time_limit=time_limit, node_limit=node_limit)
                if res.bound is None or res.status not in ("optimal", "time_limit", "node_limit"):
                    continue  # 'infeasible' over a non-empty box is a numerical failure: bound kept
                margin = pad * (1.0 + abs(res.bound))
                if k == L - 1:
                    if sense == "min":
                        out_lo = max(out_lo, res.bound - margin)
                    else:
                        out_hi = min(out_hi, res.bound + margin)
                elif sense == "min":
                    lowers[k][j] = max(lowers[k][j], res.bound - margin)
                else:
                    uppers[k][j] = min(uppers[k][j], res.bound + margin)
        if k < L - 1:
            out_lo, out_hi = _intersect_propagate(net, lo, hi, lowers, uppers, k + 1, out_lo, out_hi)
    return NeuronBounds(lo, hi, tuple(lowers), tuple(uppers), out_lo, out_hi, "milp", b.stable_tol)
