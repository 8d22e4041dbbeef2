"""The results of the error-bound stage, as values: the certified epsilon with its box tree and
witness (:class:`EpsilonResult`), the outcome of the MILP counterexample search
(:class:`ErrorSearchResult`) and the paper's grid estimate (:class:`GridEstimate`).

Frozen dataclasses; the first two round-trip through JSON with ``to_dict`` / ``from_dict``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from verify.errors import Verdict

__all__ = ["EpsilonResult", "ErrorSearchResult", "GridEstimate", "Progress", "SearchStatus", "Status"]

#: How :func:`~verify.epsilon.certify.certify_epsilon` ended: the target ratio was reached, or a
#: budget (leaves, time) ran out first (the bound is certified either way).
Status = Literal["target_met", "budget_exhausted"]
#: The verdict of :func:`~verify.epsilon.search.search_error_counterexample`.
SearchStatus = Literal["refuted", "verified", "inconclusive"]
#: A progress callback ``progress(count, upper, lower)``: boxes or leaves so far, the largest open
#: bound, the best (rigorous) error found.
Progress = Callable[[int, float, float], None]


@dataclass(frozen=True)
class EpsilonResult:
    """A certified upper bound of :math:`\\sup_{Z_w} |\\varphi_u/u_s - N|` with its box tree and witness.

    Attributes
    ----------
    epsilon
        The certified bound as an exact decimal string (what a certificate states).
    epsilon_float
        ``float(epsilon)`` (for display; the string is the claim).
    lower
        Rigorous lower bound of the error at ``witness`` (a lower bound of the sup).
    witness
        The witness point in network-input order (its JSON decimals are the exact point evaluated).
    tree
        Pre-order bisection tree: a split dimension ``i`` (bisect at the midpoint along input ``i``,
        lower half first), ``-1`` for a first-order leaf or a ``{"taylor": [...]}`` object for a
        second-order leaf (:mod:`verify.epsilon.taylor`); tiles the box ``[box_lower, box_upper]``.
    leaves
        Number of leaves.
    ratio
        ``epsilon / lower``.
    status
        ``'target_met'`` (``ratio <= target_ratio``) or ``'budget_exhausted'``.
    seconds
        Wall-clock time.
    worst_lower, worst_upper
        The leaf box whose bound is largest.
    worst_bound
        Its rigorous bound (rounded up to a double).
    box_lower, box_upper
        The tiled box as exact strings (decimal or ``p/q``), in network-input order.
    inputs
        Network input names.
    target_ratio
        The requested ratio.
    evaluations
        Boxes evaluated in floating point (steering) and rigorously.
    """

    epsilon: str
    epsilon_float: float
    lower: float
    witness: tuple[float, ...]
    tree: tuple[int | dict[str, Any], ...]
    leaves: int
    ratio: float
    status: Status
    seconds: float
    worst_lower: tuple[float, ...]
    worst_upper: tuple[float, ...]
    worst_bound: float
    box_lower: tuple[str, ...]
    box_upper: tuple[str, ...]
    inputs: tuple[str, ...]
    target_ratio: float
    evaluations: tuple[int, int] = (0, 0)

    @property
    def target_met(self) -> bool:
        """True when ``status == 'target_met'``."""
        return self.status == "target_met"

    def epsilon_lower(self) -> dict[str, Any]:
        """The certificate's ``epsilon_lower`` entry: ``{"value": lower, "point": witness}``."""
        return {"value": self.lower, "point": list(self.witness)}

    def to_dict(self) -> dict[str, Any]:
        """The result as a JSON-ready dict (read back by :meth:`from_dict`)."""
        return {
            "epsilon": self.epsilon,
            "epsilon_float": self.epsilon_float,
            "lower": self.lower,
            "witness": list(self.witness),
            "epsilon_lower": self.epsilon_lower(),
            "tree": list(self.tree),
            "leaves": self.leaves,
            "ratio": self.ratio,
            "status": self.status,
            "seconds": self.seconds,
            "worst_leaf": {"lower": list(self.worst_lower), "upper": list(self.worst_upper), "bound": self.worst_bound},
            "box": {"lower": list(self.box_lower), "upper": list(self.box_upper)},
            "inputs": list(self.inputs),
            "target_ratio": self.target_ratio,
            "evaluations": list(self.evaluations),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> EpsilonResult:
        """The result written by :meth:`to_dict` (``evaluations`` may be absent)."""
        w = d["worst_leaf"]
        return cls(
            epsilon=str(d["epsilon"]),
            epsilon_float=float(d["epsilon_float"]),
            lower=float(d["lower"]),
            witness=tuple(float(x) for x in d["witness"]),
            tree=tuple(x if isinstance(x, dict) else int(x) for x in d["tree"]),
            leaves=int(d["leaves"]),
            ratio=float(d["ratio"]),
            status=d["status"],
            seconds=float(d["seconds"]),
            worst_lower=tuple(float(x) for x in w["lower"]),
            worst_upper=tuple(float(x) for x in w["upper"]),
            worst_bound=float(w["bound"]),
            box_lower=tuple(str(x) for x in d["box"]["lower"]),
            box_upper=tuple(str(x) for x in d["box"]["upper"]),
            inputs=tuple(str(x) for x in d["inputs"]),
            target_ratio=float(d["target_ratio"]),
            evaluations=tuple(int(x) for x in d.get("evaluations", (0, 0))),  # type: ignore[arg-type]
        )


@dataclass(frozen=True)
class ErrorSearchResult:
    """Outcome of :func:`~verify.epsilon.search.search_error_counterexample`.

    Attributes
    ----------
    status
        ``'refuted'`` (``point`` is a re-evaluated counterexample), ``'verified'`` (every box of the
        partition has a relaxation bound at most the claim) or ``'inconclusive'``.
    point
        The counterexample (network-input order; its JSON decimals are the exact point evaluated),
        or the best point found, or None.
    error
        Rigorous lower bound of the error at ``point`` (None without a point).
    claimed
        The claim, as an exact string.
    upper
        Largest box bound of the partition (an upper bound of the sup when ``'verified'``), or None.
    boxes, milps
        Boxes of the final partition examined, MILPs solved.
    seconds
        Wall-clock time.
    reason
        One line explaining the status.
    """

    status: SearchStatus
    point: tuple[float, ...] | None
    error: float | None
    claimed: str
    upper: float | None
    boxes: int
    milps: int
    seconds: float
    reason: str = ""

    @property
    def verdict(self) -> Verdict:
        """The status as a :class:`~verify.errors.Verdict`."""
        return Verdict(self.status)

    def to_dict(self) -> dict[str, Any]:
        """The result as a JSON-ready dict (read back by :meth:`from_dict`)."""
        return {
            "status": self.status,
            "point": None if self.point is None else list(self.point),
            "error": self.error,
            "claimed": self.claimed,
            "upper": self.upper,
            "boxes": self.boxes,
            "milps": self.milps,
            "seconds": self.seconds,
            "reason": self.reason,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ErrorSearchResult:
        """The result written by :meth:`to_dict` (counts, seconds and reason may be absent)."""
        pt = d.get("point")
        return cls(d["status"], None if pt is None else tuple(float(x) for x in pt), d.get("error"), str(d["claimed"]),
                   d.get("upper"), int(d.get("boxes", 0)), int(d.get("milps", 0)), float(d.get("seconds", 0.0)),
                   str(d.get("reason", "")))


@dataclass(frozen=True)
class GridEstimate:
    """The paper's estimate: the largest error on a uniform grid (a lower estimate of the sup).

    Attributes
    ----------
    value
        Largest sampled ``|phi_u/u_scale - N|`` (floating point).
    point
        Where it is attained.
    spacing
        The largest spacing between neighbouring grid points along any input.
    points
        Grid points per input.
    """

    value: float
    point: tuple[float, ...]
    spacing: float
    points: tuple[int, ...]

    @property
    def total(self) -> int:
        """Grid points in all."""
        return int(np.prod(self.points))
