"""The one strict reader of input files outside the trusted kernel (JSON, and the text layer of TOML).

:func:`read_json` answers every bad file with one :class:`~verify.errors.InputError` line naming
the file and, where there is one, the field (the CLI prints it and exits 2):

* the path is missing, a directory, not a regular file (a FIFO or a device would block or never
  end), unreadable, larger than :data:`~verify.numeric.limits.MAX_FILE_BYTES`, or not UTF-8;
* the text is not JSON, or nests deeper than :data:`~verify.numeric.limits.MAX_JSON_DEPTH` (checked on the
  text before parsing: Python's parser would raise ``RecursionError``);
* an object has a duplicate key (the standard library keeps the last one silently; a reader that
  keeps the first would see another value);
* a number is ``NaN``/``Infinity``, overflows a double (``1e400``), or exceeds the digit and
  exponent limits of :mod:`verify.numeric.limits`.

Numbers come back as Python ``int`` and ``float`` (exact decimal strings stay strings). The kernel
(:mod:`verify.check`) has its own reader for certificates and does not import this module.
"""

from __future__ import annotations

import json
import math
import os
import re
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from verify.errors import InputError
from verify.numeric.limits import MAX_DIGITS, MAX_FILE_BYTES, MAX_JSON_DEPTH, check_number_text

__all__ = ["check_input_file", "read_text", "read_json", "parse_json", "json_depth"]

_STRING = re.compile(r'"[^"\\]*(?:\\.[^"\\]*)*"', re.S)
_NOT_BRACKET = re.compile(r"[^\[\]{}]+")


def check_input_file(path: str | Path, *, what: str = "file") -> int:
    """Check that ``path`` is a readable-looking regular file within the size limit; return its
    size. Readers of other formats (ONNX, torch) call it before handing the path to their library.

    Raises
    ------
    InputError
        Missing, a directory, a pipe or device (reading one would block or never end), too large.
    """
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise InputError(f"{p}: no such {what}") from None
    except NotADirectoryError:
        raise InputError(f"{p}: no such {what} (a parent of the path is a file)") from None
    except OSError as exc:
        raise InputError(f"{p}: cannot read the {what} ({exc.strerror or type(exc).__name__})") from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError(f"{p}: is a directory, expected a {what}")
    if not stat.S_ISREG(st.st_mode):
        raise InputError(f"{p}: not a regular file (a pipe or a device), expected a {what}")
    if st.st_size > MAX_FILE_BYTES:
        raise InputError(f"{p}: {st.st_size} bytes, larger than the limit of {MAX_FILE_BYTES} for a {what}")
    return st.st_size


def read_text(path: str | Path, *, what: str = "file") -> str:
    """The UTF-8 text of a regular file, or one :class:`InputError` line naming the path.

    Parameters
    ----------
    path
        The file.
    what
        What the file should be, for the messages (``"network file"``, ``"problem file"``).
    """
    p = Path(path)
    check_input_file(p, what=what)
    try:
        with open(p, "rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except PermissionError:
        raise InputError(f"{p}: cannot read the {what} (permission denied)") from None
    except OSError as exc:
        raise InputError(f"{p}: cannot read the {what} ({exc.strerror or type(exc).__name__})") from None
    if len(raw) > MAX_FILE_BYTES:
        raise InputError(f"{p}: larger than the limit of {MAX_FILE_BYTES} bytes for a {what}")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{p}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start})") from None


def read_json(path: str | Path, *, what: str = "JSON file") -> Any:
    """Read and strictly parse a JSON file (see the module docstring for what is rejected)."""
    return parse_json(read_text(path, what=what), source=str(path))


def parse_json(text: str, *, source: str) -> Any:
    """Strictly parse JSON text; ``source`` (a file name) prefixes every message."""
    if json_depth(text) > MAX_JSON_DEPTH:
        raise InputError(f"{source}: JSON nested more than {MAX_JSON_DEPTH} levels deep (the limit)")
    try:
        data = json.loads(text, object_pairs_hook=_object, parse_float=_float, parse_int=_int,
                          parse_constant=_constant)
    except json.JSONDecodeError as exc:
        raise InputError(f"{source}: not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}") from None
    except RecursionError:  # pragma: no cover - json_depth bounds the nesting first
        raise InputError(f"{source}: JSON nested too deeply") from None
    for where, problem in _problems(data):
        raise InputError(f"{source}: {where or '(top level)'}: {problem}")
    return data


def json_depth(text: str) -> int:
    """Largest nesting depth of ``[``/``{`` outside strings (a pre-parse count, linear time; the
    count stops at the first depth beyond :data:`~verify.numeric.limits.MAX_JSON_DEPTH`)."""
    brackets = _NOT_BRACKET.sub("", _STRING.sub("", text))
    depth = best = 0
    for ch in brackets:
        if ch in "[{":
            depth += 1
            if depth > best:
                best = depth
                if best > MAX_JSON_DEPTH:
                    return best
        else:
            depth -= 1
    return best


# ------------------------------------------------------------------------------------------------
# parser hooks: a bad value becomes a marker, reported with its path once parsing is done
# ------------------------------------------------------------------------------------------------
class _Bad:
    """A number the reader refuses, with the reason."""

    __slots__ = ("reason",)

    def __init__(self, reason: str) -> None:
        self.reason = reason


class _DuplicateKeys(dict):  # type: ignore[type-arg]
    """An object in which ``key`` occurs twice."""

    duplicate: str = ""


def _object(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            bad = _DuplicateKeys(pairs)
            bad.duplicate = k
            return bad
        out[k] = v
    return out


def _shown(text: str) -> str:
    return text if len(text) <= 40 else text[:37] + "..."


def _float(text: str) -> float | _Bad:
    try:
        check_number_text(text, "number")
    except InputError as exc:
        return _Bad(str(exc).removeprefix("number: "))
    x = float(text)
    if not math.isfinite(x):
        return _Bad(f"number {_shown(text)} overflows a double (expected a finite number, |x| < 1.8e308)")
    return x


def _int(text: str) -> int | _Bad:
    if len(text.lstrip("-")) > MAX_DIGITS:
        return _Bad(f"integer {_shown(text)} has more than {MAX_DIGITS} digits")
    return int(text)


def _constant(name: str) -> _Bad:
    return _Bad(f"expected a finite number, found the non-finite constant {name} (not JSON)")


def _problems(data: Any) -> Iterator[tuple[str, str]]:
    """``(path, reason)`` of every refused value, in document order (iterative: no recursion)."""
    stack: list[tuple[Any, str]] = [(data, "")]
    while stack:
        obj, where = stack.pop()
        if isinstance(obj, _Bad):
            yield where, obj.reason
        elif isinstance(obj, dict):
            if isinstance(obj, _DuplicateKeys):
                yield where, f"duplicate key {obj.duplicate!r} (each key may appear once)"
            items = [(v, f"{where}.{k}" if where else str(k)) for k, v in obj.items()]
            stack.extend(reversed(items))
        elif isinstance(obj, list):
            stack.extend(reversed([(v, f"{where}[{i}]") for i, v in enumerate(obj)]))
