"""The result of a level method and what every method shares: the closed-form workspace faces,
the origin check and the re-evaluation of the witness (:func:`finish`)."""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from verify.errors import IllPosedError
from verify.level.problem import LevelProblem
from verify.numeric import tolerances as tol
from verify.numeric.arrays import readonly

log = logging.getLogger(__name__)

__all__ = ["LevelResult", "best_face", "check_origin", "finish", "workspace_faces"]


@dataclass(frozen=True)
class LevelResult:
    """The level and how it was found.

    Attributes
    ----------
    level
        The level ``c`` (a floating-point optimum; the certificate makes it a proof).
    witness
        The minimiser ``z*``.
    active
        Which piece attains it: ``{"kind": "network", "sign": +1/-1, ...}`` or
        ``{"kind": "workspace", "input": name, "side": "upper"/"lower"}``.
    method
        ``'qp'``, ``'miqp'`` or ``'scip'``.
    seconds
        Wall-clock time.
    witness_output
        ``N(T z*)`` by the plain forward pass.
    stats
        Method-specific counts (regions, QPs, nodes, ...).
    """

    level: float
    witness: np.ndarray
    active: Mapping[str, Any]
    method: str
    seconds: float
    witness_output: float
    stats: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "witness", readonly(self.witness))

    def to_dict(self) -> dict[str, Any]:
        """The result as JSON-ready data."""
        return {
            "level": self.level,
            "witness": self.witness.tolist(),
            "witness_output": self.witness_output,
            "active": dict(self.active),
            "method": self.method,
            "seconds": self.seconds,
            "stats": dict(self.stats),
        }


def workspace_faces(problem: LevelProblem) -> list[tuple[float, np.ndarray, dict[str, Any]]]:
    """Closed-form minima of z'Pz over each workspace exit half-space of the level problem: a list of
    ``(b^2 / a'P^{-1}a, z, active)``, one per finite face."""
    T, Pinv = problem.T, np.linalg.inv(problem.P)
    out = []
    for i, name in enumerate(problem.network.inputs):
        a = T[i]
        q = float(a @ Pinv @ a)
        for side, b, sgn in (("upper", problem.upper[i], 1.0), ("lower", problem.lower[i], -1.0)):
            if q <= 0 or not math.isfinite(b):
                continue
            z = b * (Pinv @ a) / q
            out.append((b * b / q, z, {"kind": "workspace", "input": name, "side": side, "value": float(b)}))
    return out


def check_origin(problem: LevelProblem) -> None:
    """Raise :class:`IllPosedError` when the origin itself violates the level problem's tightened bound."""
    y0 = float(problem.network.forward(np.zeros(problem.network.n_inputs)))
    if abs(y0) >= problem.bound:
        raise IllPosedError(
            f"network: |N(0)| = {abs(y0):.6g} >= u_bar/u_scale - epsilon = {problem.bound:.6g}; the origin itself "
            "violates the tightened constraint, so no level exists"
        )


def best_face(problem: LevelProblem) -> tuple[float, np.ndarray, dict[str, Any]]:
    """The best of :func:`workspace_faces` as (value, point, active piece): ``(inf, 0, {"kind": "none"})``
    without a face."""
    faces = workspace_faces(problem)
    if not faces:
        return math.inf, np.zeros(problem.n), {"kind": "none"}
    return min(faces, key=lambda f: f[0])


def finish(problem: LevelProblem, val: float, z: np.ndarray, active: Mapping[str, Any], method: str, t0: float,
           stats: dict[str, Any], *, witness_tol: float = tol.LEVEL_WITNESS_TOL) -> LevelResult:
    """The :class:`LevelResult` of a method, its witness re-evaluated with the forward pass.

    Parameters
    ----------
    problem
        The level problem.
    val, z, active
        The level, its minimiser and the active piece.
    method
        The method's name.
    t0
        ``time.perf_counter()`` at the start.
    stats
        The method's counts; ``witness_doubt`` and ``value_reevaluated`` are added.
    witness_tol
        A network witness may miss the bound by this much before it is flagged as doubtful.

    Returns
    -------
    LevelResult

    Raises
    ------
    IllPosedError
        ``val`` is infinite (no face and no violating piece).
    """
    if not math.isfinite(val):
        raise IllPosedError("level: the safe set is unbounded in every direction (no face and no violating piece)")
    x = problem.T @ z
    y = float(problem.network.forward(x))
    if active.get("kind") == "network":
        miss = problem.bound - active["sign"] * y
        if miss > witness_tol:
            log.warning("level witness re-evaluates %.3g inside the bound", miss)
            stats["witness_doubt"] = miss
    value = float(z @ problem.P @ z)
    stats["value_reevaluated"] = value
    return LevelResult(level=float(val), witness=z, active=dict(active), method=method,
                       seconds=time.perf_counter() - t0, witness_output=y, stats=stats)
