"""Pure interval functions with python-flint ``arb`` as the outward-rounding engine.

An :class:`Interval` holds two exact ``arb`` endpoints (zero-radius balls). Each operation computes
candidate endpoint values as ``arb`` balls (which contain the true values) and keeps the exact
``lower()`` of the lowest and ``upper()`` of the highest: inf-sup interval arithmetic, rounded
outward at the working precision of ``flint.ctx.prec`` (53 bits by default).

Why not plain ``arb`` balls: a ball is midpoint-radius with a 30-bit radius, so every union
widens an interval by about 1e-9 of its width (``[-1, 1]`` becomes ``[-1.000000002, ...]`` and then
falls outside the domain of ``asin``), wide products lose tightness (``arb(0, 1) * arb(0, 1)`` is
``[+/- 1.01]``) and ``arb(0, 1) ** 2`` is ``nan``. Monotone functions are evaluated at the
endpoints, ``sin``/``cos`` at the endpoints plus their extreme values when a critical point may lie
inside. Every result contains the true range.

Domain checks are the caller's business (see :mod:`verify.model.evaluate`); the functions here
assume their argument lies in the domain.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from decimal import Decimal
from fractions import Fraction

from flint import arb, ctx, fmpq

Scalar = int | float | Fraction | Decimal | str | arb


def to_arb(x: Scalar) -> arb:
    """A ball containing the exact value of ``x`` (a float is its exact binary value; a decimal
    string or ``Decimal`` its exact decimal; ``"p/q"`` the ratio)."""
    if isinstance(x, arb):
        return x
    if isinstance(x, bool):
        raise TypeError("bool is not a number")
    if isinstance(x, int):
        return arb(x)
    if isinstance(x, float):
        if not math.isfinite(x):
            raise ValueError(f"non-finite value {x}")
        return arb(x)  # a double is exact in arb
    if isinstance(x, (str, Decimal)):
        x = Fraction(str(x))
    if isinstance(x, Fraction):
        return arb(fmpq(x.numerator, x.denominator))
    raise TypeError(f"cannot convert {type(x).__name__} to arb")


def _extra(x: Scalar) -> arb:
    """x converted with 30 extra bits, so that rounding to the working precision afterwards
    (``lower()``/``upper()``) loses at most one unit in the last place."""
    if isinstance(x, arb):
        return x
    with ctx.workprec(ctx.prec + 30):
        return to_arb(x)


@functools.lru_cache(maxsize=4096)
def constant(value: Fraction, prec: int) -> Interval:
    """Cached tight enclosure of an exact constant at precision ``prec``."""
    return Interval.point(value)


def _down(x: Scalar) -> arb:
    return _extra(x).lower()


def _up(x: Scalar) -> arb:
    return _extra(x).upper()


@dataclass(frozen=True)
class Interval:
    """The closed interval [lo, hi] with exact ``arb`` endpoints (lo <= hi)."""

    lo: arb
    hi: arb

    @classmethod
    def point(cls, x: Scalar) -> Interval:
        """The tightest interval at the working precision containing the exact value of ``x``."""
        return cls(_down(x), _up(x))

    @classmethod
    def of(cls, lo: Scalar, hi: Scalar) -> Interval:
        """An interval containing [lo, hi] (exact when both endpoints are doubles)."""
        return cls(_down(lo), _up(hi))

    @classmethod
    def from_ball(cls, b: arb) -> Interval:
        """The interval enclosing an ``arb`` ball.

        Parameters
        ----------
        b
            A ball.

        Returns
        -------
        Interval
            ``[lower(b), upper(b)]``.
        """
        return cls(b.lower(), b.upper())

    def ball(self) -> arb:
        """An ``arb`` ball containing the interval (slightly wider: 30-bit radius)."""
        return self.lo.union(self.hi)

    def is_finite(self) -> bool:
        """True when both end points are finite.

        Returns
        -------
        bool
        """
        return bool(self.lo.is_finite() and self.hi.is_finite())

    def contains_zero(self) -> bool:
        """True when 0 lies in the interval.

        Returns
        -------
        bool
        """
        return not (self.lo > 0 or self.hi < 0)

    def contains(self, x: Scalar) -> bool:
        """True when the exact value of ``x`` is certainly inside."""
        with ctx.workprec(ctx.prec + 30):
            b = to_arb(x)
            return bool(b >= self.lo and b <= self.hi)

    def bounds(self) -> tuple[float, float]:
        """Outward-rounded float bounds."""
        return lower_float(self.lo), upper_float(self.hi)

    def __repr__(self) -> str:
        lo, hi = self.bounds()
        return f"[{lo!r}, {hi!r}]"


def lower_float(x: arb) -> float:
    """The largest double <= every point of ``x``."""
    lo = x.lower()
    f = float(lo)
    if not math.isfinite(f):
        return f
    if arb(f) > lo:
        f = math.nextafter(f, -math.inf)
    return f


def upper_float(x: arb) -> float:
    """The smallest double >= every point of ``x``."""
    hi = x.upper()
    f = float(hi)
    if not math.isfinite(f):
        return f
    if arb(f) < hi:
        f = math.nextafter(f, math.inf)
    return f


def _min(a: arb, b: arb) -> arb:
    return min(b, a)  # exact balls: comparisons are decided


def _max(a: arb, b: arb) -> arb:
    return max(b, a)


_NAN = arb("nan")


def _hull(*balls: arb) -> Interval:
    if not all(b.is_finite() for b in balls):
        return Interval(_NAN, _NAN)  # comparisons with nan are False: keep it visible instead
    lo = balls[0].lower()
    hi = balls[0].upper()
    for b in balls[1:]:
        lo = _min(lo, b.lower())
        hi = _max(hi, b.upper())
    return Interval(lo, hi)


def add(a: Interval, b: Interval) -> Interval:
    """``a + b``: ``[a.lo + b.lo, a.hi + b.hi]`` rounded outward, so it encloses every ``x + y``
    with ``x`` in ``a`` and ``y`` in ``b``."""
    return Interval((a.lo + b.lo).lower(), (a.hi + b.hi).upper())


def sub(a: Interval, b: Interval) -> Interval:
    """``a - b``: ``[a.lo - b.hi, a.hi - b.lo]`` rounded outward, so it encloses every ``x - y``
    with ``x`` in ``a`` and ``y`` in ``b``."""
    return Interval((a.lo - b.hi).lower(), (a.hi - b.lo).upper())


def neg(a: Interval) -> Interval:
    """``-a``: ``[-a.hi, -a.lo]``, exact."""
    return Interval(-a.hi, -a.lo)  # exact


def mul(a: Interval, b: Interval) -> Interval:
    """``a * b``: the hull of the four end-point products, rounded outward, so it encloses every
    ``x * y`` with ``x`` in ``a`` and ``y`` in ``b``."""
    return _hull(a.lo * b.lo, a.lo * b.hi, a.hi * b.lo, a.hi * b.hi)


def inv(b: Interval) -> Interval:
    """1/b for an interval not containing 0."""
    return Interval((1 / b.hi).lower(), (1 / b.lo).upper())


def div(a: Interval, b: Interval) -> Interval:
    """a/b for b not containing 0."""
    return mul(a, inv(b))


def _ipow(x: arb, k: int) -> arb:
    """x**k for a point x >= 0 by repeated squaring (a ball containing the value)."""
    result = arb(1)
    base = x
    while k:
        if k & 1:
            result = result * base
        k >>= 1
        if k:
            base = base * base
    return result


def _spow(x: arb, k: int) -> arb:
    """x**k for a point x of any sign."""
    return -_ipow(-x, k) if (x < 0 and k % 2 == 1) else _ipow(abs(x), k)


def pow_int(x: Interval, k: int) -> Interval:
    """x**k for an integer k >= 0; even powers of intervals containing 0 start at 0."""
    if k == 0:
        return Interval(arb(1), arb(1))
    if k == 1:
        return x
    if k % 2 == 1 or x.lo >= 0 or x.hi <= 0:  # monotone on the interval
        return _hull(_spow(x.lo, k), _spow(x.hi, k))
    m = _max(-x.lo, x.hi)
    return Interval(arb(0), _ipow(m, k).upper())


def monotone(fn_name: str, x: Interval) -> Interval:
    """Range of a monotone elementary function (``sqrt``, ``exp``, ``log``, ``asin``, ``acos``,
    ``atan``; ``tan`` on an interval without a pole) from its values at the endpoints."""
    return _hull(getattr(x.lo, fn_name)(), getattr(x.hi, fn_name)())


def _wide(x: Interval) -> bool:
    """Width near a full period, or arguments so large that the float estimate of the period
    index below is unreliable: then [-1, 1] is returned (always a valid bound)."""
    flo, fhi = float(x.lo), float(x.hi)
    return fhi - flo >= 6.0 or max(abs(flo), abs(fhi)) > 1e6


def _extremes(x: Interval, offset: arb) -> list[arb]:
    """Values (-1)**k at the points offset + k*pi that may lie in x."""
    pi = arb.pi()
    off = float(offset)
    kmin = math.floor((float(x.lo) - off) / math.pi) - 1
    kmax = math.ceil((float(x.hi) - off) / math.pi) + 1
    out = []
    for k in range(kmin, kmax + 1):
        t = offset + k * pi
        if t < x.lo or t > x.hi:  # certainly outside
            continue
        out.append(arb(1) if k % 2 == 0 else arb(-1))
    return out


_FULL = Interval(arb(-1), arb(1))


def cos(x: Interval) -> Interval:
    """Range of cos over the interval."""
    if _wide(x):
        return _FULL
    return _hull(x.lo.cos(), x.hi.cos(), *_extremes(x, arb(0)))


def sin(x: Interval) -> Interval:
    """Range of sin over the interval."""
    if _wide(x):
        return _FULL
    return _hull(x.lo.sin(), x.hi.sin(), *_extremes(x, arb.pi() / 2))
