"""Exact numbers for the kernel: the strict certificate reader, its limits, exact linear algebra.

Standard library and python-flint only. Every number of a certificate becomes the exact
:class:`fractions.Fraction` of the decimal (or ``"p/q"`` ratio) it spells.
"""

from __future__ import annotations

import json
import re
from fractions import Fraction as Q
from typing import Any

from flint import arb, fmpq


class CheckFailure(Exception):
    """A link of the certificate does not hold. ``link`` names it; ``"structure"`` means the input
    cannot be read as a certificate at all (the CLI exits 2 for it, 1 for any other link)."""

    def __init__(self, link: str, message: str) -> None:
        super().__init__(f"{link}: {message}")
        self.link = link

    def __reduce__(self) -> tuple[Any, ...]:
        # a failure found in a worker process (``--jobs``) arrives with its link and message
        return _restore_failure, (type(self), self.link, str(self))


def _restore_failure(cls: type[CheckFailure], link: str, text: str) -> CheckFailure:
    exc = Exception.__new__(cls)
    Exception.__init__(exc, text)
    exc.link = link
    return exc


#: (exit 2), never a long computation. Real certificates stay far inside them.
MAX_DIGITS = 400          #: digits in one number (mantissa, or numerator/denominator of "p/q")
MAX_EXPONENT = 400        #: |e| of a decimal exponent ("1e400" is allowed, "1e401" is not)
MAX_NESTING = 64          #: depth of JSON nesting (certificates need about 6)
MAX_EXPR_CHARS = 20_000   #: characters of one expression
MAX_EXPR_DEPTH = 80       #: nesting depth of one expression tree (definitions inlined)
MAX_EXPR_NODES = 20_000   #: nodes of one expression with every definition inlined
MAX_POWER = 64            #: largest integer exponent ``x**k``
MAX_BISECTIONS = 200      #: depth of a box tree (boxes below 2^-200 of the root carry no information)
MAX_STATES = 24           #: flat coordinates n (exact elimination on n x n matrices is cubic in n)
MAX_NEURONS = 4096        #: hidden neurons of the network, all layers together
MAX_LAYERS = 32           #: layers of the network

_NUMBER = re.compile(r"([+-]?)(\d*)\.?(\d*)(?:[eE]([+-]?\d+))?\Z", re.ASCII)  # ASCII digits only: "٣" is not a digit here
_RATIO = re.compile(r"[+-]?(\d+)/(\d+)\Z", re.ASCII)


class _BadNumber:
    """A JSON number outside the limits; reported with its JSON path after parsing."""

    __slots__ = ("text",)

    def __init__(self, text: str) -> None:
        self.text = text

    def __repr__(self) -> str:
        return self.text if len(self.text) <= 40 else self.text[:37] + "..."


def _parse_decimal(text: str) -> Q | None:
    """The exact value of a decimal or ``p/q`` string within the limits, else None."""
    t = text.strip()
    if len(t) > 3 * MAX_DIGITS:
        return None
    m = _RATIO.match(t)
    if m:
        if len(m.group(1)) > MAX_DIGITS or len(m.group(2)) > MAX_DIGITS or int(m.group(2)) == 0:
            return None
        return Q(t)
    return _decimal(t)


def _decimal(t: str) -> Q | None:
    """:func:`_parse_decimal` for a text without spaces and not a ratio (every JSON number)."""
    m = _NUMBER.match(t)
    if not m:
        return None
    sign, ip, fp, ex = m.groups()
    if not (ip or fp) or len(ip) + len(fp) > MAX_DIGITS:
        return None
    e = 0
    if ex is not None:
        if len(ex) > 6 or abs(int(ex)) > MAX_EXPONENT:
            return None
        e = int(ex)
    k = e - len(fp)  # the value is int(ip fp) * 10^k, exactly
    n = int(ip + fp)
    q = Q(n * 10**k) if k >= 0 else Q(n, 10**-k)
    return -q if sign == "-" else q


def _json_number(text: str) -> Q | _BadNumber:
    # JSON's grammar has no spaces or "/" in a number: _parse_decimal without its strip and ratio
    q = _decimal(text) if len(text) <= 3 * MAX_DIGITS else None
    return _BadNumber(text) if q is None else q


def _json_int(text: str, _small: dict[str, Q] = {}) -> Q | _BadNumber:  # noqa: B006 - a cache, never returned
    """:func:`_json_number` for a JSON integer: the short ones (split dimensions, leaf markers,
    small counts: most integers of a certificate) from a cache of immutable Fractions."""
    q = _small.get(text)
    if q is None:
        q = _json_number(text)
        if len(text) <= 3 and isinstance(q, Q):
            _small[text] = q
    return q


class _Duplicate(Exception):
    pass


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out = dict(pairs)
    if len(out) == len(pairs):
        return out
    out = {}
    for k, v in pairs:  # the first key written twice, as it comes
        if k in out:
            raise _Duplicate(k)
        out[k] = v
    return out  # pragma: no cover - unreachable: fewer keys than pairs means a duplicate


def _within_limits(data: Any) -> bool:
    """Whether :func:`_scan_paths` finds nothing to reject (the same elements, without building a
    path for each: half of the reading time of a large certificate went to the paths)."""
    stack: list[tuple[Any, int]] = [(data, 0)]
    while stack:
        x, depth = stack.pop()
        items = x.values() if isinstance(x, dict) else x
        if depth >= MAX_NESTING and len(items):
            return False  # its elements are deeper than MAX_NESTING
        for v in items:
            if isinstance(v, (dict, list)):
                stack.append((v, depth + 1))
            elif isinstance(v, _BadNumber):
                return False
    return True


def _scan(data: Any) -> None:
    """Reject nesting beyond MAX_NESTING and numbers beyond the limits, naming the JSON path."""
    if isinstance(data, (dict, list)) and _within_limits(data):
        return
    _scan_paths(data)


def _scan_paths(data: Any) -> None:
    """:func:`_scan`, each element with its JSON path (the first one rejected is named)."""
    stack: list[tuple[Any, str, int]] = [(data, "", 0)]
    while stack:
        x, path, depth = stack.pop()
        if depth > MAX_NESTING:
            raise CheckFailure("structure", f"{path or 'certificate'}: nested deeper than {MAX_NESTING} levels")
        if isinstance(x, _BadNumber):
            raise CheckFailure("structure", f"{path}: number {x!r} exceeds the limits ({MAX_DIGITS} digits, exponent {MAX_EXPONENT})")
        if isinstance(x, dict):
            stack.extend((v, f"{path}.{k}" if path else str(k), depth + 1) for k, v in x.items())
        elif isinstance(x, list):
            stack.extend((v, f"{path}[{i}]", depth + 1) for i, v in enumerate(x))


def load_exact(text: str | bytes, where: str = "certificate") -> Any:
    """Strict JSON with every number as the exact Fraction of the decimal it spells.

    Rejected (``structure`` failure naming ``where`` and the field): invalid JSON or UTF-8, a key
    written twice in one object (readers that keep the first and the last would see different
    claims), NaN/Infinity, nesting deeper than :data:`MAX_NESTING`, numbers beyond
    :data:`MAX_DIGITS` digits or a decimal exponent beyond :data:`MAX_EXPONENT`."""
    if isinstance(text, bytes):
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise CheckFailure("structure", f"{where}: not UTF-8 text (byte {exc.start})") from None

    def bad_constant(name: str) -> Any:
        raise CheckFailure("structure", f"{where}: {name} is not a number")

    try:
        data = json.loads(text, parse_float=_json_number, parse_int=_json_int,
                          parse_constant=bad_constant, object_pairs_hook=_no_duplicates)
    except _Duplicate as exc:
        raise CheckFailure("structure", f"{where}: key {str(exc)!r} appears twice in one object") from None
    except RecursionError:
        raise CheckFailure("structure", f"{where}: nested deeper than {MAX_NESTING} levels") from None
    except json.JSONDecodeError as exc:
        raise CheckFailure("structure", f"{where}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") from None
    try:
        _scan(data)
    except CheckFailure as exc:
        raise CheckFailure("structure", f"{where}: {str(exc).split(': ', 1)[1]}") from None
    return data


def num(x: Any, where: str) -> Q:
    """An exact number (a parsed JSON number, a decimal or ``"p/q"`` string within the limits)."""
    if isinstance(x, Q):
        return x
    if isinstance(x, str):
        q = _parse_decimal(x)
        if q is not None:
            return q
        raise CheckFailure("structure", f"{where}: expected an exact number within the limits "
                                        f"({MAX_DIGITS} digits, exponent {MAX_EXPONENT}), found {_short(x)}")
    raise CheckFailure("structure", f"{where}: expected an exact number, found {_short(x)}")


def _short(x: Any) -> str:
    r = repr(x) if not isinstance(x, (dict, list)) else type(x).__name__
    return r if len(r) <= 40 else r[:37] + "..."


def vec(x: Any, n: int | None, where: str) -> list[Q]:
    """A list of ``n`` exact numbers."""
    if not isinstance(x, list) or (n is not None and len(x) != n):
        raise CheckFailure("structure", f"{where}: expected a list of {n} numbers")
    return [num(v, f"{where}[{i}]") for i, v in enumerate(x)]


def mat(x: Any, r: int, c: int, where: str) -> list[list[Q]]:
    """An ``r`` x ``c`` matrix of exact numbers."""
    if not isinstance(x, list) or len(x) != r:
        raise CheckFailure("structure", f"{where}: expected {r} rows")
    return [vec(row, c, f"{where}[{i}]") for i, row in enumerate(x)]


def ball(lo: Q, hi: Q) -> arb:
    """An arb ball containing the rational interval [lo, hi]."""
    a, b = arb(fmpq(lo.numerator, lo.denominator)), arb(fmpq(hi.numerator, hi.denominator))
    return a.union(b)


def exact(x: Q) -> arb:
    """The rational ``x`` as an arb ball (exact when representable, else a tight enclosure)."""
    return arb(fmpq(x.numerator, x.denominator))


# ---------------------------------------------------------------- exact linear algebra -------
# ---------------------------------------------------------------- exact linear algebra -------
def inverse(M: list[list[Q]]) -> list[list[Q]]:
    """The exact inverse of a square rational matrix (Gauss-Jordan)."""
    n = len(M)
    A = [row[:] + [Q(int(i == j)) for j in range(n)] for i, row in enumerate(M)]
    for c in range(n):
        p = next((r for r in range(c, n) if A[r][c] != 0), None)
        if p is None:
            raise CheckFailure("gain", "P is singular")
        A[c], A[p] = A[p], A[c]
        piv = A[c][c]
        A[c] = [v / piv for v in A[c]]
        for r in range(n):
            if r != c and A[r][c] != 0:
                f = A[r][c]
                A[r] = [a - f * b for a, b in zip(A[r], A[c])]
    return [row[n:] for row in A]


def psd_pivots(M: list[list[Q]]) -> tuple[bool, bool]:
    """(positive definite, positive semidefinite) of a symmetric matrix, by exact symmetric
    elimination (a zero pivot is allowed for PSD only when its whole row is zero)."""
    A = [row[:] for row in M]
    n, pd = len(A), True
    for k in range(n):
        d = A[k][k]
        if d < 0:
            return False, False
        if d == 0:
            pd = False
            if any(A[k][j] != 0 for j in range(k, n)):
                return False, False
            continue
        for i in range(k + 1, n):
            f = A[i][k] / d
            if f:
                for j in range(k, n):
                    A[i][j] -= f * A[k][j]
    return pd, True


def quad(u: list[Q], M: list[list[Q]]) -> Q:
    """The exact quadratic form u'Mu."""
    return sum((u[i] * sum((M[i][j] * u[j] for j in range(len(u))), Q(0)) for i in range(len(u))), Q(0))
