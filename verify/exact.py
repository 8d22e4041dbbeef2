"""Exact numbers in text: the decimal (or ``"p/q"``) spelling of a rational, used wherever a
certificate or a result states an exact value."""

from __future__ import annotations

from decimal import Decimal, localcontext
from fractions import Fraction


def exact_str(x: Fraction | int | str) -> str:
    """An exact decimal string when the rational has one (denominator 2^a 5^b), else ``"p/q"``."""
    q = Fraction(x)
    d = q.denominator
    for p in (2, 5):
        while d % p == 0:
            d //= p
    if d != 1:
        return f"{q.numerator}/{q.denominator}"
    with localcontext() as ctx:
        ctx.prec = 400
        s = format(Decimal(q.numerator) / Decimal(q.denominator), "f")
    if "." in s:
        s = s.rstrip("0").rstrip(".")
    return s or "0"
