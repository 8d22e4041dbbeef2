"""Exact numbers in text: the decimal (or ``"p/q"``) spelling of a rational, used wherever a
certificate or a result states an exact value. The spelling is the model grammar's own
(:func:`verify.model.expr.exact_string`), so that expressions and data read back identically."""

from __future__ import annotations

from fractions import Fraction

from verify.model.expr import exact_string


def exact_str(x: Fraction | int | str) -> str:
    """An exact decimal string when the rational has one (denominator 2^a 5^b), else ``"p/q"``."""
    return exact_string(Fraction(x))
