"""Interval bounds of every pre-activation over an input box, rounded outward.

Layer by layer: for the first layer the result is the exact range of ``w_j x + b_j`` over the box
widened only by a rigorous floating-point error bound (the standard ``gamma_n`` bound of a dot
product, applied outward); looser from the second layer on. These bounds become big-M constants
(:mod:`verify.encoding.bigm`), so each is a valid bound of the true pre-activation: a bound that
is too tight is unsound, one that is too loose only slows the MILP. Pure numpy.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from verify.bounds.types import NeuronBounds, check_box
from verify.network.core import ReluNetwork
from verify.numeric import tolerances as tol
from verify.solvers.options import check_nonneg

__all__ = [
    "TINY",
    "UNIT_ROUNDOFF",
    "affine_interval",
    "gamma",
    "interval_bounds",
    "propagate",
]

#: Unit roundoff of binary64.
UNIT_ROUNDOFF = 2.0**-53
#: The smallest normal double: covers underflow in the error bounds (per term).
TINY = 2.0**-1022


def gamma(n: int) -> float:
    """An upper bound of ``gamma_n = n u / (1 - n u)``, doubled as a margin.

    Parameters
    ----------
    n
        The number of rounded operations in a dot product or sum.

    Returns
    -------
    float
        ``2 (n + 2) u / (1 - (n + 2) u)`` with ``u`` = :data:`UNIT_ROUNDOFF`.
    """
    nu = (n + 2) * UNIT_ROUNDOFF
    return 2.0 * nu / (1.0 - nu)


def affine_interval(
    W: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Enclosure of ``{W h + b : lo <= h <= hi}``, rounded outward.

    The floating-point sums are off by at most ``gamma_{n+1} (|W| max(|lo|, |hi|) + |b|)`` in any
    summation order (FMA only helps); that amount, doubled, is subtracted/added, then one more
    ``nextafter`` outward.

    Parameters
    ----------
    W, b
        The affine map.
    lo, hi
        The box of ``h``.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        Lower and upper bounds of ``W h + b``.
    """
    Wp, Wm = np.maximum(W, 0.0), np.minimum(W, 0.0)
    zl = Wp @ lo + Wm @ hi + b
    zu = Wp @ hi + Wm @ lo + b
    mag = np.abs(W) @ np.maximum(np.abs(lo), np.abs(hi)) + np.abs(b)
    err = gamma(W.shape[1] + 1) * mag + (W.shape[1] + 2) * TINY
    zl = np.nextafter(zl - err, -np.inf)
    zu = np.nextafter(zu + err, np.inf)
    return zl, zu


def propagate(
    net: ReluNetwork,
    lo: np.ndarray,
    hi: np.ndarray,
    lowers: list[np.ndarray],
    uppers: list[np.ndarray],
    start: int,
    *,
    within: tuple[float, float] | None = None,
) -> tuple[float, float]:
    """Interval-propagate from layer ``start`` on, intersecting with any bounds already present.

    Parameters
    ----------
    net
        The network.
    lo, hi
        The input box.
    lowers, uppers
        Per hidden layer bounds; updated in place (entries ``start..``, appended when missing).
    start
        The first layer to propagate (its inputs are the post-activations of ``start - 1``).
    within
        Output bounds already known, ``(out_lo, out_hi)``: the result is intersected with them.

    Returns
    -------
    (float, float)
        The output bounds.
    """
    L = len(net.weights)
    if start == 0:
        hl, hu = lo, hi
    else:
        hl, hu = np.maximum(lowers[start - 1], 0.0), np.maximum(uppers[start - 1], 0.0)
    for k in range(start, L):
        zl, zu = affine_interval(net.weights[k], net.biases[k], hl, hu)
        if k == L - 1:
            if within is None:
                return float(zl[0]), float(zu[0])
            return max(within[0], float(zl[0])), min(within[1], float(zu[0]))
        if k < len(lowers):
            zl, zu = np.maximum(zl, lowers[k]), np.minimum(zu, uppers[k])
            lowers[k], uppers[k] = zl, zu
        else:
            lowers.append(zl)
            uppers.append(zu)
        hl, hu = np.maximum(zl, 0.0), np.maximum(zu, 0.0)
    raise AssertionError("unreachable")  # pragma: no cover


def interval_bounds(net: ReluNetwork, lower: ArrayLike, upper: ArrayLike, *, stable_tol: float = tol.STABLE_TOL) -> NeuronBounds:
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
    stable_tol = check_nonneg("stable_tol", stable_tol)
    lowers: list[np.ndarray] = []
    uppers: list[np.ndarray] = []
    ol, ou = propagate(net, lo, hi, lowers, uppers, 0)
    return NeuronBounds(lo, hi, tuple(lowers), tuple(uppers), ol, ou, "interval", stable_tol)

