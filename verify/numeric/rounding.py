"""Directed rounding of exact rationals to doubles (the safe side of a bound)."""

from __future__ import annotations

import math
from fractions import Fraction


def float_up(q: Fraction) -> float:
    """The smallest double >= q."""
    f = float(q)
    return f if Fraction(f) >= q else math.nextafter(f, math.inf)


def float_down(q: Fraction) -> float:
    """The largest double <= q."""
    f = float(q)
    return f if Fraction(f) <= q else math.nextafter(f, -math.inf)
