"""Exact numbers of the error-bound stage: reading an exact value, moving between ``arb``,
``fmpq`` and :class:`~fractions.Fraction`, and rounding an epsilon to a short decimal.

Directed rounding to doubles is :func:`verify.numeric.rounding.float_up` /
:func:`~verify.numeric.rounding.float_down`; exact spellings are
:func:`verify.numeric.exact.exact_str`. What is here is specific to the enclosures (the exact value
of an ``arb`` endpoint) or to publishing epsilon (rounding a rational to significant decimals).
"""

from __future__ import annotations

import math
from decimal import ROUND_CEILING, ROUND_FLOOR, Decimal, localcontext
from fractions import Fraction

from flint import arb, fmpq

from verify.errors import InputError
from verify.model.spec import exact_number

__all__ = ["ExactNumber", "arb_exact", "arb_of", "exact_value", "fmpq_fraction", "round_decimal"]

#: What the stage accepts where it wants an exact number: a float is its binary value, a string
#: (or ``Decimal``) its decimal or ``"p/q"`` value.
ExactNumber = Fraction | int | float | str | Decimal


def exact_value(x: ExactNumber, where: str) -> Fraction:
    """The exact rational value of ``x``.

    Parameters
    ----------
    x
        A Fraction, an int, a finite float (its binary value) or a decimal / ``"p/q"`` string
        (or ``Decimal``, read through its string).
    where
        The argument's name, for the error message.

    Returns
    -------
    Fraction
        The value.

    Raises
    ------
    InputError
        For a bool, a non-finite float, a malformed string or any other type.
    """
    if isinstance(x, bool):
        raise InputError(f"{where}: expected a number, found {x!r}")
    if isinstance(x, Fraction):
        return x
    if isinstance(x, int):
        return Fraction(x)
    if isinstance(x, float):
        if not math.isfinite(x):
            raise InputError(f"{where}: expected a finite number, found {x!r}")
        return Fraction(x)
    if isinstance(x, (str, Decimal)):
        return exact_number(str(x), where)
    raise InputError(f"{where}: expected a number, found {type(x).__name__}")


def round_decimal(q: Fraction, digits: int, *, up: bool) -> str:
    """``q`` rounded up (or down) to ``digits`` significant decimals, as a plain decimal string.

    Parameters
    ----------
    q
        The exact value.
    digits
        Significant decimal digits kept (>= 1).
    up
        Round towards +infinity (True) or -infinity (False).

    Returns
    -------
    str
        A decimal string ``s`` (no exponent, no trailing zeros) with ``Fraction(s) >= q`` when
        ``up``, ``Fraction(s) <= q`` otherwise.
    """
    if q == 0:
        return "0"
    with localcontext() as c:
        c.prec = 400
        d = Decimal(q.numerator) / Decimal(q.denominator)
        exact_d = Fraction(d) == q
        c.prec = digits
        c.rounding = ROUND_CEILING if up else ROUND_FLOOR
        r = +d
    if not exact_d:  # the 400-digit quotient was itself rounded: step once more outward
        rq = Fraction(r)
        if (up and rq < q) or (not up and rq > q):
            with localcontext() as c:
                c.prec = digits
                r = r.next_plus() if up else r.next_minus()
    s = format(r, "f")
    if "." in s:
        s = s.rstrip("0").rstrip(".")
    return s


def arb_exact(x: arb) -> Fraction:
    """The exact value of the midpoint of an ``arb`` ball.

    Use it on the zero-radius endpoints ``x.lower()`` / ``x.upper()``, whose midpoint is the
    endpoint itself.

    Parameters
    ----------
    x
        A finite ball.

    Returns
    -------
    Fraction
        Its midpoint, exactly.
    """
    m_, e_ = x.mid().man_exp()
    man, exp = int(m_), int(e_)
    return Fraction(man * 2**exp) if exp >= 0 else Fraction(man, 2**-exp)


def arb_of(x: Fraction) -> arb:
    """The ``arb`` ball of the exact rational ``x`` (rounded outward at the working precision).

    Parameters
    ----------
    x
        The value.

    Returns
    -------
    arb
        A ball containing ``x``.
    """
    return arb(fmpq(x.numerator, x.denominator))


def fmpq_fraction(x: fmpq) -> Fraction:
    """The flint rational ``x`` as a :class:`~fractions.Fraction`.

    Parameters
    ----------
    x
        The value.

    Returns
    -------
    Fraction
        The same value.
    """
    return Fraction(int(x.p), int(x.q))
