"""The result types of the direct route: the ray-casting estimate, a counterexample, the outcome of
a fixed-level branch and bound and the largest certified level (frozen, with ``to_dict``)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from decimal import Decimal
from fractions import Fraction
from typing import Any

import numpy as np

from verify.errors import Verdict
from verify.numeric.arrays import readonly

__all__ = ["LEAF_KINDS", "Counterexample", "DirectCheck", "DirectResult", "Point", "RayCastResult", "exact_double"]


def exact_double(x: float | Fraction) -> str:
    """The exact value of a double as a plain decimal (its finite expansion, no exponent), or a
    Fraction as ``p/q`` (an integer as itself)."""
    if isinstance(x, Fraction):
        return str(x.numerator) if x.denominator == 1 else f"{x.numerator}/{x.denominator}"
    return format(Decimal(x), "f") if x != int(x) else str(int(x))


def _freeze(obj: Any, *arrays: str) -> None:
    for name in arrays:  # frozen dataclasses: the arrays become read-only copies
        object.__setattr__(obj, name, readonly(getattr(obj, name)))


def _freeze_tree(obj: Any) -> None:
    _freeze(obj, "root_lower", "root_upper")
    object.__setattr__(obj, "tree", tuple(int(t) for t in obj.tree))
    object.__setattr__(obj, "leaf_kinds", tuple(obj.leaf_kinds))


#: Leaf kinds of a direct tree.
LEAF_KINDS = ("outside", "inside")


#: A point in z: a sequence of doubles or a 1-d array.
Point = Sequence[float] | np.ndarray


@dataclass(frozen=True)
class RayCastResult:
    """Ray-casting estimate of the exact-constraint limit (an upper estimate).

    Attributes
    ----------
    limit
        min over directions of t^2, t the first crossing of |phi_u(t d, K t d)| = u_bar along the
        direction d (d'Pd = 1); an upper estimate of the largest admissible level.
    point
        The crossing point t d of the best direction, on the violating side (in floats).
    directions
        Number of directions sampled.
    crossings
        How many of them cross within the scanned length.
    refined
        Whether the best direction was refined by a local minimisation over the sphere.
    sampled_limit
        The minimum over the sampled directions alone (before refinement).
    seed, seconds
        Sampler seed; wall-clock time.
    """

    limit: float
    point: np.ndarray
    directions: int
    crossings: int
    refined: bool
    sampled_limit: float
    seed: int
    seconds: float

    def __post_init__(self) -> None:
        _freeze(self, "point")

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict (points and levels as exact decimals where the certificate needs them)."""
        return {"limit": self.limit, "point": self.point.tolist(), "directions": self.directions,
                "crossings": self.crossings, "refined": self.refined, "sampled_limit": self.sampled_limit,
                "seed": self.seed, "seconds": self.seconds}


@dataclass(frozen=True)
class Counterexample:
    """A point z with z'Pz <= level exactly and |phi_u(z, Kz)| > u_bar (or phi_u undefined at z),
    re-evaluated at :data:`~verify.numeric.tolerances.DIRECT_HIGH_PRECISION` bits.

    Attributes
    ----------
    z
        The point (doubles, exact).
    q
        z'Pz rounded up to a double (exact rational value <= q).
    u_lower, u_upper
        Outward-rounded bounds of phi_u(z, Kz) (NaN when undefined).
    kind
        ``'violation'`` or ``'undefined'``.
    """

    z: np.ndarray
    q: float
    u_lower: float
    u_upper: float
    kind: str

    def __post_init__(self) -> None:
        _freeze(self, "z")

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict (points and levels as exact decimals where the certificate needs them)."""
        return {"z": [exact_double(float(x)) for x in self.z], "q": self.q, "u_lower": self.u_lower,
                "u_upper": self.u_upper, "kind": self.kind}


@dataclass(frozen=True)
class DirectCheck:
    """Outcome of the fixed-level branch and bound (:func:`certify_direct`).

    Attributes
    ----------
    level
        The level c asked for.
    verdict
        VERIFIED (tree closed), REFUTED (counterexample) or INCONCLUSIVE (budget or depth cap).
    boxes
        Boxes examined.
    tree, leaf_kinds
        Pre-order bisection tree and leaf kinds over ``root_lower``/``root_upper`` (VERIFIED only;
        empty otherwise).
    root_lower, root_upper
        The root box (dyadic doubles).
    counterexample
        The refuting point (REFUTED only).
    reason
        One line on how it ended.
    seconds
        Wall-clock time.
    """

    level: float
    verdict: Verdict
    boxes: int
    tree: tuple[int, ...]
    leaf_kinds: tuple[str, ...]
    root_lower: np.ndarray
    root_upper: np.ndarray
    counterexample: Counterexample | None
    reason: str
    seconds: float

    def __post_init__(self) -> None:
        _freeze_tree(self)

    @property
    def certified(self) -> bool:
        """The verdict is VERIFIED."""
        return self.verdict is Verdict.VERIFIED

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict (points and levels as exact decimals where the certificate needs them)."""
        return {
            "level": exact_double(self.level), "verdict": self.verdict.value, "boxes": self.boxes,
            "root": {"lower": [exact_double(float(x)) for x in self.root_lower],
                     "upper": [exact_double(float(x)) for x in self.root_upper]},
            "tree": list(self.tree), "leaf_kinds": list(self.leaf_kinds),
            "counterexample": None if self.counterexample is None else self.counterexample.to_dict(),
            "reason": self.reason, "seconds": self.seconds,
        }


@dataclass(frozen=True)
class DirectResult:
    """The largest level certified directly on phi_u, and a refuted level above it.

    Attributes
    ----------
    model, gain
        Names.
    certified_level
        Proven: E(P, certified_level) lies in {z : |phi_u(z, Kz)| <= u_bar} (phi_u defined on it),
        by the tree below; 0.0 (and an empty tree) when nothing was certified within the budget.
    refuted_level
        Proven: ``counterexample`` lies in E(P, refuted_level) and violates the constraint.
    counterexample
        The refuting point, re-evaluated at high precision.
    ray_cast
        The ray-casting estimate used to start.
    rel_gap
        (refuted_level - certified_level) / refuted_level.
    converged
        rel_gap <= rel_tol.
    method
        ``'best_first'`` or ``'bisection'``.
    boxes
        Boxes examined in total.
    tree, leaf_kinds, root_lower, root_upper
        The proof of ``certified_level`` (pre-order bisection tree, see the module docstring).
    rel_tol, seconds
        The tolerance asked for; wall-clock time (ray casting included unless ``ray`` was given).
    """

    model: str
    gain: str
    certified_level: float
    refuted_level: float
    counterexample: Counterexample
    ray_cast: RayCastResult
    rel_gap: float
    converged: bool
    method: str
    boxes: int
    tree: tuple[int, ...] = field(repr=False)
    leaf_kinds: tuple[str, ...] = field(repr=False)
    root_lower: np.ndarray = field(repr=False)
    root_upper: np.ndarray = field(repr=False)
    rel_tol: float = 1e-3
    seconds: float = 0.0

    def __post_init__(self) -> None:
        _freeze_tree(self)

    @property
    def ratio(self) -> float:
        """certified_level / ray-cast limit."""
        return self.certified_level / self.ray_cast.limit

    @property
    def leaves(self) -> int:
        """Number of leaves of the proof tree."""
        return len(self.leaf_kinds)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict; the levels, the root box and the counterexample as exact decimals."""
        return {
            "model": self.model, "gain": self.gain,
            "certified_level": exact_double(self.certified_level),
            "refuted_level": exact_double(self.refuted_level),
            "counterexample": self.counterexample.to_dict(),
            "ray_cast": self.ray_cast.to_dict(),
            "rel_gap": self.rel_gap, "converged": self.converged, "method": self.method,
            "boxes": self.boxes, "leaves": self.leaves,
            "root": {"lower": [exact_double(float(x)) for x in self.root_lower],
                     "upper": [exact_double(float(x)) for x in self.root_upper]},
            "tree": list(self.tree), "leaf_kinds": list(self.leaf_kinds),
            "rel_tol": self.rel_tol, "seconds": self.seconds,
        }
