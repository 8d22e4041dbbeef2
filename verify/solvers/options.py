"""Validation of the solver options shared by every stage (time limits, gaps, tolerances).

Messages name the argument, the expected and the found value (:class:`verify.errors.InputError`).
"""

from __future__ import annotations

import math

from verify.errors import InputError

__all__ = ["check_limit", "check_nonneg"]


def check_limit(name: str, value: float | None) -> float | None:
    """A positive limit (seconds, nodes) or ``None`` for no limit.

    Parameters
    ----------
    name
        The argument's name, for the message.
    value
        The value given.

    Returns
    -------
    float or None
        ``float(value)``, or ``None``.

    Raises
    ------
    InputError
        ``value`` is not a positive number (booleans and NaN included).
    """
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (value > 0):
        raise InputError(f"{name}: expected a positive number or None, found {value!r}")
    return float(value)


def check_nonneg(name: str, value: float) -> float:
    """A finite number ``>= 0`` (a gap, a pad, a tolerance).

    Parameters
    ----------
    name
        The argument's name, for the message.
    value
        The value given.

    Returns
    -------
    float
        ``float(value)``.

    Raises
    ------
    InputError
        ``value`` is negative, infinite, NaN or not a number.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (value >= 0) or math.isinf(value):
        raise InputError(f"{name}: expected a finite number >= 0, found {value!r}")
    return float(value)
