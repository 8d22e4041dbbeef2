"""Exact numbers in text: the decimal (or ``"p/q"``) spelling of a rational, used wherever a
certificate, a result or an expression states an exact value (the model grammar spells its
constants with :func:`exact_string`, so expressions and data read back identically), and the
one reader of exact numbers from files, :func:`exact_number`."""

from __future__ import annotations

import math
import re
from decimal import Decimal, InvalidOperation
from fractions import Fraction
from typing import Any

from verify.errors import InputError
from verify.numeric.limits import MAX_DIGITS, MAX_MAGNITUDE, check_decimal_exponent, check_number_text

__all__ = ["decimal_string", "exact_number", "exact_number_fields", "exact_str", "exact_string", "is_terminating"]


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


_DECIMAL = re.compile(r"^[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?$")
_RATIO = re.compile(r"^[+-]?[0-9]+/[0-9]+$")


def exact_number(value: object, where: str, *, floats: bool = False) -> Fraction:
    """Read an exact number: the one parser of exact numbers outside the trusted kernel.

    Accepted: a decimal string (``"0.3"``, ``"-2.5e5"``), a ratio string ``"p/q"``, an ``int``, a
    :class:`~fractions.Fraction`, a finite :class:`~decimal.Decimal` (a TOML float read with
    ``parse_float=Decimal``) and, with ``floats``, a finite binary float read as the decimal it
    spells (``repr``: a JSON number of a certificate). Within the limits of
    :mod:`verify.numeric.limits` (digits, exponent, :data:`~verify.numeric.limits.MAX_MAGNITUDE`),
    checked before any big integer is built.

    Parameters
    ----------
    value
        The value read from a file.
    where
        The file and field, the start of every error message.
    floats
        Admit binary floats (JSON numbers). Without it a float is refused with a hint to quote it
        (model files, where every number is a string), and messages ask for a decimal string.

    Returns
    -------
    Fraction
        The exact value.

    Raises
    ------
    InputError
        Anything else, a non-finite value, a zero denominator, or a number beyond the limits
        (one line naming ``where``, the expected and the found value).
    """
    x = _exact_number(value, where, floats)
    if abs(x) > MAX_MAGNITUDE:
        raise InputError(f"{where}: {_clip(str(value))} is out of range (|x| <= 1e300)")
    return x


def _clip(text: str, limit: int = 40) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _exact_number(value: object, where: str, floats: bool) -> Fraction:
    expected = "a number" if floats else "a decimal string"
    if isinstance(value, bool):
        raise InputError(f"{where}: expected {expected}, found bool {value!r}")
    if isinstance(value, int):
        if len(str(abs(value))) > MAX_DIGITS:
            raise InputError(f"{where}: integer with more than {MAX_DIGITS} digits")
        return Fraction(value)
    if isinstance(value, Fraction):
        return value
    if isinstance(value, Decimal):
        if not value.is_finite():
            raise InputError(f"{where}: expected a finite decimal, found {value}")
        t = value.as_tuple()
        check_decimal_exponent(int(t.exponent), len(t.digits), where, str(value))
        return Fraction(value)
    if isinstance(value, float):
        if not floats:
            raise InputError(f"{where}: expected a decimal string, found the binary float {value!r} "
                             f"(write it as a string, e.g. \"{value!r}\")")
        if not math.isfinite(value):
            raise InputError(f"{where}: expected a finite number, found {value!r}")
        return Fraction(repr(value))  # a JSON number denotes the decimal it spells
    if isinstance(value, str):
        s = value.strip()
        check_number_text(s, where)
        if _DECIMAL.match(s):
            try:
                return Fraction(Decimal(s))
            except InvalidOperation:  # pragma: no cover - the regex admits only valid decimals
                pass
        if _RATIO.match(s):
            p, q = s.split("/")
            if int(q) == 0:
                raise InputError(f"{where}: zero denominator in {value!r}")
            return Fraction(int(p), int(q))
        if floats:
            raise InputError(f"{where}: expected a number, or a decimal or 'p/q' string, found {_clip(repr(value))}")
        raise InputError(f"{where}: expected a decimal string (e.g. \"0.3\", \"2.5e5\") or \"p/q\", found {value!r}")
    raise InputError(f"{where}: expected {expected}, found {type(value).__name__} {_clip(repr(value))}")


def exact_number_fields(value: Any, *, keep_spelling: bool = True) -> tuple[Any, Any]:
    """The JSON rule of :mod:`verify.cli.app`'s docstring for one value: ``(float form, exact form)``.

    Parameters
    ----------
    value : str, int, Fraction or list of them
        An exact number as a certificate spells it (a decimal or ``"p/q"`` string), an int or a
        :class:`~fractions.Fraction`; or a list of them.
    keep_spelling : bool
        Keep a string as it is written (a certificate's own spelling, default); False writes every
        value as its exact decimal when it has one, else ``"p/q"``.

    Returns
    -------
    tuple
        The nearest double (a list of them for a list) and the exact spelling (a string, or a list
        of strings), for the fields ``<key>`` and ``<key>_exact``.

    Raises
    ------
    TypeError
        If ``value`` is not a string, int, Fraction or list of them (a float is not exact).
    ValueError
        If a string does not spell a number.
    """
    if isinstance(value, (list, tuple)):
        pairs = [exact_number_fields(v, keep_spelling=keep_spelling) for v in value]
        return [a for a, _ in pairs], [b for _, b in pairs]
    if isinstance(value, bool) or not isinstance(value, (str, int, Fraction)):
        raise TypeError(f"expected an exact number, found {type(value).__name__}")
    q = Fraction(value)
    return float(q), (value if isinstance(value, str) and keep_spelling else exact_string(q))
