"""Exact numbers in text: the decimal (or ``"p/q"``) spelling of a rational, used wherever a
certificate, a result or an expression states an exact value (the model grammar spells its
constants with :func:`exact_string`, so expressions and data read back identically)."""

from __future__ import annotations

from fractions import Fraction


def is_terminating(v: Fraction) -> bool:
    """True when v has a finite decimal expansion (denominator 2^a 5^b)."""
    d = v.denominator
    for p in (2, 5):
        while d % p == 0:
            d //= p
    return d == 1


def decimal_string(v: Fraction) -> str:
    """Exact decimal spelling of a terminating decimal (``Fraction(3, 10)`` -> ``"0.3"``)."""
    if not is_terminating(abs(v)):
        raise ValueError(f"{v} is not a terminating decimal")
    sign = "-" if v < 0 else ""
    v = abs(v)
    k = 0
    while (v * 10**k).denominator != 1:
        k += 1
    digits = str((v * 10**k).numerator)
    if k == 0:
        return sign + digits
    digits = digits.rjust(k + 1, "0")
    return f"{sign}{digits[:-k]}.{digits[-k:]}"


def exact_string(v: Fraction) -> str:
    """Decimal spelling if terminating, else ``"p/q"`` (the contract's exact-ratio form)."""
    return decimal_string(v) if is_terminating(abs(v)) else f"{v.numerator}/{v.denominator}"



def exact_str(x: Fraction | int | str) -> str:
    """An exact decimal string when the rational has one (denominator 2^a 5^b), else ``"p/q"``."""
    return exact_string(Fraction(x))
