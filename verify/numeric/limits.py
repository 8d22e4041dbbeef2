"""Size limits on every input the toolkit reads outside the trusted kernel, named in one place.

A limit turns an input that would take minutes, gigabytes or the Python stack (a 100,000-deep JSON
array, ``"1e99999999"``, ``0*nu**10000000``, a chain of definitions that square each other) into a
one-line :class:`~verify.errors.InputError` that names the file and the field (exit 2). Real inputs
stay far inside them.

The expression and number limits equal those of the kernel (``verify/check/numbers.py``), which
keeps its own copy on purpose (the kernel imports nothing from the toolkit): a model accepted here
gives a certificate the kernel can read. Larger limits accept more and cost more time at worst;
smaller ones reject more. :func:`check_number_text` is the guard for exact number strings; the
expression limits are applied by :mod:`verify.model.expr`.
"""

from __future__ import annotations

import re

from verify.errors import InputError

__all__ = [
    "MAX_FILE_BYTES", "MAX_JSON_DEPTH", "MAX_DIGITS", "MAX_EXPONENT", "MAX_MAGNITUDE", "MAX_EXPR_CHARS",
    "MAX_EXPR_DEPTH", "MAX_EXPR_NODES", "MAX_POWER", "MAX_EXACT_BITS", "check_number_text",
    "check_decimal_exponent",
]

#: Bytes of one input file (JSON, TOML). The shipped certificates are below 2 MB.
MAX_FILE_BYTES = 256 * 1024 * 1024
#: Depth of JSON nesting (network and problem files need 4, certificates about 6).
MAX_JSON_DEPTH = 64
#: Digits of one number: its mantissa, or the numerator/denominator of a ``"p/q"`` ratio.
MAX_DIGITS = 400
#: Largest ``|e|`` of a decimal exponent (``1e400`` passes this limit; as a double it is still
#: rejected by the float readers, which need a finite value).
MAX_EXPONENT = 400
#: Largest ``|x|`` of an exact number of a model file (a parameter, a bound, ``u_e``): the double
#: evaluators overflow near 1.8e308. Numeric literals in expressions have the same limit.
MAX_MAGNITUDE = 10**300
#: Characters of one expression string (a model's ``phi_u``, a definition...).
MAX_EXPR_CHARS = 20_000
#: Nesting depth of one expression tree, with every definition inlined.
MAX_EXPR_DEPTH = 80
#: Nodes of one expression tree with every definition inlined (counted as a tree: a definition used
#: twice counts twice, so definitions that square each other cannot hide an exponential size).
MAX_EXPR_NODES = 20_000
#: Largest integer exponent ``x**k``, and largest product of the exponents of nested powers
#: (``(x**8)**8`` is ``x**64``).
MAX_POWER = 64
#: Bits of the numerator or denominator of an exact intermediate value (exact evaluation of a
#: rational expression such as ``u_e``): about 30,000 decimal digits.
MAX_EXACT_BITS = 100_000

_SIGNED_DECIMAL = re.compile(r"[+-]?(?P<int>[0-9]*)(?:\.(?P<frac>[0-9]*))?(?:[eE](?P<exp>[+-]?[0-9]+))?")
_RATIO = re.compile(r"[+-]?(?P<p>[0-9]+)/(?P<q>[0-9]+)")


def check_number_text(text: str, where: str) -> None:
    """Raise :class:`InputError` if the number spelled by ``text`` exceeds :data:`MAX_DIGITS` or
    :data:`MAX_EXPONENT`; anything that is not a plain decimal or ``p/q`` spelling passes (the
    caller's own parser reports it).

    Call it before ``Fraction(text)`` or ``Decimal(text)`` is turned into a Fraction: both build the
    exact integer ``10**e``, which takes minutes for ``"1e99999999"``.
    """
    s = text.strip()
    if len(s) > 3 * MAX_DIGITS + 20:
        raise InputError(f"{where}: number too long ({len(s)} characters; at most {MAX_DIGITS} digits)")
    m = _RATIO.fullmatch(s)
    if m:
        if max(len(m["p"]), len(m["q"])) > MAX_DIGITS:
            raise InputError(f"{where}: ratio {_short(s)} has more than {MAX_DIGITS} digits")
        return
    m = _SIGNED_DECIMAL.fullmatch(s)
    if not m:
        return
    if len(m["int"] or "") + len(m["frac"] or "") > MAX_DIGITS:
        raise InputError(f"{where}: number {_short(s)} has more than {MAX_DIGITS} digits")
    exp = m["exp"]
    if exp is not None and (len(exp.lstrip("+-").lstrip("0")) > 6 or abs(int(exp)) > MAX_EXPONENT):
        raise InputError(f"{where}: exponent of {_short(s)} is out of range (|e| <= {MAX_EXPONENT})")


def check_decimal_exponent(exponent: int, digits: int, where: str, shown: str) -> None:
    """The same limits for a :class:`decimal.Decimal` (``as_tuple()`` exponent and digit count),
    e.g. a TOML float read with ``parse_float=Decimal``."""
    if digits > MAX_DIGITS:
        raise InputError(f"{where}: number {_short(shown)} has more than {MAX_DIGITS} digits")
    if abs(exponent + digits - 1) > MAX_EXPONENT:
        raise InputError(f"{where}: exponent of {_short(shown)} is out of range (|e| <= {MAX_EXPONENT})")


def _short(s: str, limit: int = 40) -> str:
    return repr(s if len(s) <= limit else s[: limit - 3] + "...")
