"""Result types of :mod:`verify.regions`: polytopes, activation regions and boundary facets.

All are frozen dataclasses with read-only arrays and ``to_dict``/``from_dict`` (plain JSON types).

Row labels name the constraint each H-row came from:

``"neuron:<g>"``
    hidden neuron ``g`` (global index over all hidden layers, layer by layer); on a region where
    the neuron is active the row is ``-(w x + beta) <= 0``, otherwise ``w x + beta <= 0``, with
    ``w x + beta`` its pre-activation composed down to the input;
``"lower:<i>"`` / ``"upper:<i>"``
    the box face ``x_i >= lower_i`` / ``x_i <= upper_i`` of network input ``i``;
``"output:upper"`` / ``"output:lower"``
    the tightened constraint ``network(x) <= bound`` / ``network(x) >= -bound``;
``"facet"``
    (boundary facets only) the facet's own hyperplane.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from verify.errors import DimensionError, InputError
from verify.numeric import tolerances
from verify.numeric.arrays import readonly
from verify.solvers.lp import chebyshev_ball


def _checked(a: ArrayLike, *, ndim: int, name: str) -> np.ndarray:
    """A read-only float copy of ``a`` with ``ndim`` dimensions and finite entries."""
    arr = readonly(a)
    if ndim == 2 and arr.size == 0:
        arr = readonly(arr.reshape(0, arr.shape[1] if arr.ndim == 2 else 0))
    if arr.ndim != ndim:
        raise DimensionError(f"{name}: expected {ndim} dimensions, found {arr.ndim}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: found a non-finite value")
    return arr


def _as_float_list(x: np.ndarray) -> list[Any]:
    return np.asarray(x, dtype=float).tolist()  # type: ignore[no-any-return]


@dataclass(frozen=True, eq=False)
class Polytope:
    """A polyhedron ``{x : A x <= b}`` (bounded for regions and union pieces, possibly unbounded
    for Z_K pieces).

    Parameters
    ----------
    A, b
        The H-representation, ``m x d`` and ``m``.
    labels
        One label per row naming its source (see the module docstring), or empty.
    vertices
        The vertices when known (bounded polytopes built by enumeration), else ``None``.
    """

    A: np.ndarray
    b: np.ndarray
    labels: tuple[str, ...] = ()
    vertices: np.ndarray | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        A = _checked(self.A, ndim=2, name="polytope.A")
        b = _checked(self.b, ndim=1, name="polytope.b")
        if A.shape[0] != b.shape[0]:
            raise DimensionError(f"polytope.b: expected {A.shape[0]} entries (rows of A), found {b.shape[0]}")
        labels = tuple(str(s) for s in self.labels)
        if labels and len(labels) != A.shape[0]:
            raise DimensionError(f"polytope.labels: expected {A.shape[0]} labels, found {len(labels)}")
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "labels", labels)
        if self.vertices is not None:
            V = _checked(self.vertices, ndim=2, name="polytope.vertices")
            if V.size and V.shape[1] != A.shape[1]:
                raise DimensionError(f"polytope.vertices: expected {A.shape[1]} columns, found {V.shape[1]}")
            object.__setattr__(self, "vertices", V)

    @property
    def dim(self) -> int:
        """Dimension of the ambient space."""
        return int(self.A.shape[1])

    @property
    def n_rows(self) -> int:
        """The number of rows of ``A x <= b``."""
        return int(self.A.shape[0])

    def contains(self, x: np.ndarray | Sequence[float], tol: float = tolerances.VERTEX_TOL) -> Any:
        """Whether ``x`` (one point ``(d,)`` or many ``(N, d)``) satisfies every row up to ``tol``
        times the row norm (a distance)."""
        X = np.asarray(x, dtype=float)
        single = X.ndim == 1
        X = np.atleast_2d(X)
        if X.shape[1] != self.dim:
            raise DimensionError(f"point: expected {self.dim} coordinates, found {X.shape[1]}")
        norms = np.linalg.norm(self.A, axis=1)
        ok = np.all(X @ self.A.T - self.b <= tol * norms, axis=1)
        return bool(ok[0]) if single else ok

    def slack(self, x: np.ndarray) -> np.ndarray:
        """``b - A x`` divided by the row norms (signed distances to the row hyperplanes)."""
        norms = np.linalg.norm(self.A, axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            return (self.b - np.asarray(x, dtype=float) @ self.A.T) / norms

    @cached_property
    def chebyshev(self) -> tuple[np.ndarray | None, float]:
        """Centre and radius of the largest inscribed ball (radius capped at
        ``REGION_RADIUS_CAP``; ``(None, -inf)`` when empty)."""
        ball = chebyshev_ball(self.A, self.b)
        return ball.center, ball.radius

    @property
    def interior_point(self) -> np.ndarray | None:
        """A point strictly inside (the Chebyshev centre), or ``None`` if the interior is empty."""
        c, r = self.chebyshev
        return c if c is not None and r > 0 else None

    def to_dict(self) -> dict[str, Any]:
        """The value as JSON-ready data."""
        d: dict[str, Any] = {"A": _as_float_list(self.A), "b": _as_float_list(self.b), "labels": list(self.labels)}
        if self.vertices is not None:
            d["vertices"] = _as_float_list(self.vertices)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Polytope:
        """The inverse of :meth:`to_dict`."""
        if not isinstance(d, Mapping) or "A" not in d or "b" not in d:
            raise InputError("polytope: expected an object with 'A' and 'b'")
        A = np.asarray(d["A"], dtype=float)
        if A.size == 0:
            A = A.reshape(0, len(d["vertices"][0]) if d.get("vertices") else 0)
        return cls(A, np.asarray(d["b"], dtype=float), tuple(d.get("labels", ())), d.get("vertices"))


@dataclass(frozen=True, eq=False)
class Region:
    """A full-dimensional activation region inside the box, with the network's affine piece.

    Parameters
    ----------
    pattern
        Activation of every hidden neuron, layer by layer (True = active). A neuron whose
        pre-activation is identically zero on the region is inactive (contract).
    polytope
        ``{x : A x <= b}`` within the box, every row a facet (no redundant or duplicate rows);
        ``polytope.labels`` names each row's source and ``polytope.vertices`` holds the vertices.
    c, c0
        ``network(x) = c @ x + c0`` on the region.
    interior_point
        A point strictly inside, at distance at least ``REGION_MIN_RADIUS`` from every facet.
    """

    pattern: tuple[bool, ...]
    polytope: Polytope
    c: np.ndarray
    c0: float
    interior_point: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "pattern", tuple(bool(p) for p in self.pattern))
        c = _checked(self.c, ndim=1, name="region.c")
        if c.shape[0] != self.polytope.dim:
            raise DimensionError(f"region.c: expected {self.polytope.dim} entries, found {c.shape[0]}")
        object.__setattr__(self, "c", c)
        c0 = float(self.c0)
        if not math.isfinite(c0):
            raise InputError("region.c0: found a non-finite value")
        object.__setattr__(self, "c0", c0)
        object.__setattr__(self, "interior_point", _checked(self.interior_point, ndim=1, name="region.interior_point"))

    @property
    def sources(self) -> tuple[str, ...]:
        """Which original constraint each H-row came from (same as ``polytope.labels``)."""
        return self.polytope.labels

    @property
    def vertices(self) -> np.ndarray:
        """The vertices of the region (``polytope.vertices``)."""
        if self.polytope.vertices is None:
            raise InputError("region.polytope: no vertices stored (expected 'vertices')")
        return self.polytope.vertices

    def value(self, x: np.ndarray) -> Any:
        """The affine piece ``c @ x + c0`` at one point or many."""
        return np.asarray(x, dtype=float) @ self.c + self.c0

    def to_dict(self) -> dict[str, Any]:
        """The value as JSON-ready data."""
        return {
            "pattern": [int(p) for p in self.pattern],
            "polytope": self.polytope.to_dict(),
            "c": _as_float_list(self.c),
            "c0": float(self.c0),
            "interior_point": _as_float_list(self.interior_point),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Region:
        """The inverse of :meth:`to_dict`."""
        for key in ("pattern", "polytope", "c", "c0", "interior_point"):
            if not isinstance(d, Mapping) or key not in d:
                raise InputError(f"region: missing key '{key}'")
        return cls(
            tuple(bool(p) for p in d["pattern"]),
            Polytope.from_dict(d["polytope"]),
            np.asarray(d["c"], dtype=float),
            float(d["c0"]),
            np.asarray(d["interior_point"], dtype=float),
        )


@dataclass(frozen=True, eq=False)
class BoundaryFacet:
    """A part of a facet of one Z_K piece that lies on the boundary of the union.

    The set is ``{z : normal @ z = offset} ∩ inequalities``: the hyperplane of row ``row`` of
    piece ``piece``, restricted by that piece's other rows and by the cuts that removed the parts
    covered by neighbouring pieces (labelled ``"cut:<j>"`` for neighbour piece ``j``).

    Parameters
    ----------
    piece, row
        Index of the piece in the list given to :func:`boundary_facets`, and of the row.
    label
        Source label of that row (``"output:upper"``, ``"neuron:3"``, ``"lower:0"``...).
    normal, offset
        Unit outward normal of the piece at the facet and the offset of the hyperplane.
    inequalities
        The inequality part.
    point, radius
        A relative-interior point and the radius (capped at ``REGION_RADIUS_CAP``) of a
        ``(d - 1)``-ball around it inside the set.
    """

    piece: int
    row: int
    label: str
    normal: np.ndarray
    offset: float
    inequalities: Polytope
    point: np.ndarray
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "normal", _checked(self.normal, ndim=1, name="facet.normal"))
        object.__setattr__(self, "point", _checked(self.point, ndim=1, name="facet.point"))
        object.__setattr__(self, "offset", float(self.offset))
        object.__setattr__(self, "radius", float(self.radius))

    def as_polytope(self) -> Polytope:
        """The facet as one inequality system ``Theta z <= theta`` (the hyperplane as two opposite
        rows), the form of the paper's eq:Boundary_union."""
        P = self.inequalities
        return Polytope(
            np.vstack([self.normal[None, :], -self.normal[None, :], P.A]),
            np.concatenate([[self.offset, -self.offset], P.b]),
            ("facet", "facet") + (P.labels if P.labels else ("",) * P.n_rows),
        )

    def contains(self, x: np.ndarray, tol: float = tolerances.VERTEX_TOL) -> Any:
        """Whether ``x`` lies on the facet part (distance to the hyperplane at most ``tol``)."""
        X = np.atleast_2d(np.asarray(x, dtype=float))
        on = np.abs(X @ self.normal - self.offset) <= tol
        ok = on & np.atleast_1d(self.inequalities.contains(X, tol))
        return bool(ok[0]) if np.asarray(x).ndim == 1 else ok

    def to_dict(self) -> dict[str, Any]:
        """The value as JSON-ready data."""
        return {
            "piece": self.piece,
            "row": self.row,
            "label": self.label,
            "normal": _as_float_list(self.normal),
            "offset": self.offset,
            "inequalities": self.inequalities.to_dict(),
            "point": _as_float_list(self.point),
            "radius": self.radius,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> BoundaryFacet:
        """The inverse of :meth:`to_dict`."""
        for key in ("piece", "row", "label", "normal", "offset", "inequalities", "point", "radius"):
            if not isinstance(d, Mapping) or key not in d:
                raise InputError(f"boundary facet: missing key '{key}'")
        return cls(
            int(d["piece"]),
            int(d["row"]),
            str(d["label"]),
            np.asarray(d["normal"], dtype=float),
            float(d["offset"]),
            Polytope.from_dict(d["inequalities"]),
            np.asarray(d["point"], dtype=float),
            float(d["radius"]),
        )
