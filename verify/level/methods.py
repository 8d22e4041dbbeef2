"""The level methods by name (``qp``: per-region QPs, ``miqp``: branch and bound over the big-M
encoding) and a dispatcher."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from verify.errors import InputError
from verify.level.miqp import level_miqp
from verify.level.problem import LevelProblem
from verify.level.qp import level_qp
from verify.level.result import LevelResult

__all__ = ["METHODS", "compute_level"]

#: Level methods by name.
METHODS: dict[str, Callable[..., LevelResult]] = {"qp": level_qp, "miqp": level_miqp}


def compute_level(problem: LevelProblem, *, method: str = "qp", **kwargs: Any) -> LevelResult:
    """Dispatch to one of :data:`METHODS`.

    Parameters
    ----------
    problem
        The level problem.
    method
        ``'qp'`` or ``'miqp'``.
    **kwargs
        Passed to the method.

    Returns
    -------
    LevelResult

    Raises
    ------
    InputError
        An unknown method.
    """
    if method not in METHODS:
        raise InputError(f"method: expected one of {sorted(METHODS)}, found '{method}'")
    return METHODS[method](problem, **kwargs)
