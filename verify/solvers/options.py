"""Validation of the solver options shared by every stage (time limits, gaps, tolerances).

Messages name the argument, the expected and the found value (:class:`verify.errors.InputError`).
Both checks take ``name`` (the argument's name, for the message) and ``value`` (the value given).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from verify.errors import InputError

__all__ = ["check_limit", "check_nonneg"]


def _number(name: str, value: object, ok: Callable[[float], bool], expected: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not ok(value):
        raise InputError(f"{name}: expected {expected}, found {value!r}")
    return float(value)


def check_limit(name: str, value: float | None) -> float | None:
    """A positive limit (seconds, nodes) or ``None`` for no limit: ``float(value)``, or ``None``.

    Raises
    ------
    InputError
        ``value`` is not a positive number (booleans and NaN included).
    """
    if value is None:
        return None
    return _number(name, value, lambda v: v > 0, "a positive number or None")


def check_nonneg(name: str, value: float) -> float:
    """A finite number ``>= 0`` (a gap, a pad, a tolerance): ``float(value)``.

    Raises
    ------
    InputError
        ``value`` is negative, infinite, NaN or not a number.
    """
    return _number(name, value, lambda v: v >= 0 and not math.isinf(v), "a finite number >= 0")
