r"""Facts about a network over a box, from its full-dimensional activation regions
(:func:`verify.regions.enumerate_regions`): the stable neurons (active on every region, or dead),
the exact Lipschitz constant with respect to the Euclidean norm of the inputs,
:math:`L = \max_{\text{regions } R} \|\nabla N|_R\|_2` (a continuous piecewise-affine function
on a convex set is Lipschitz with the largest gradient norm of its full-dimensional pieces), and
the minimum and maximum over the regions' vertices (a solver-free cross-check of the MILP range).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from verify.errors import InputError
from verify.numeric.arrays import readonly

if TYPE_CHECKING:  # pragma: no cover
    from verify.network import ReluNetwork
    from verify.regions import Region

__all__ = ["NetworkFacts", "network_facts"]


def _pattern_str(p: Sequence[bool]) -> str:
    return "".join("1" if s else "0" for s in p)


@dataclass(frozen=True)
class NetworkFacts:
    """Facts about a network over a box, from its full-dimensional activation regions.

    Attributes
    ----------
    regions
        Number of full-dimensional activation regions inside the box.
    patterns
        Their activation patterns (``"1"`` active), in enumeration order.
    hidden_sizes
        Widths of the hidden layers.
    stable_active, stable_inactive
        ``(layer, neuron)`` pairs active on every region / inactive on every region (dead).
    lipschitz
        :math:`\\max_R \\|c_R\\|_2` over the regions' affine pieces ``c_R x + c0_R``.
    lipschitz_region
        Index of a region attaining it; ``lipschitz_gradient`` its gradient.
    vertex_min, vertex_max
        Minimum and maximum of the network over the box, from the regions' vertices.
    vertex_min_point, vertex_max_point
        Where they are attained.
    seconds
        Enumeration and evaluation time.
    """

    regions: int
    patterns: tuple[str, ...]
    hidden_sizes: tuple[int, ...]
    stable_active: tuple[tuple[int, int], ...]
    stable_inactive: tuple[tuple[int, int], ...]
    lipschitz: float
    lipschitz_region: int
    lipschitz_gradient: np.ndarray
    vertex_min: float
    vertex_max: float
    vertex_min_point: np.ndarray
    vertex_max_point: np.ndarray
    seconds: float = 0.0

    def __post_init__(self) -> None:
        for name in ("lipschitz_gradient", "vertex_min_point", "vertex_max_point"):
            object.__setattr__(self, name, readonly(getattr(self, name)))

    @property
    def neurons(self) -> int:
        return int(sum(self.hidden_sizes))

    @property
    def stable_neurons(self) -> int:
        """Neurons whose phase never changes over the box (active everywhere or dead)."""
        return len(self.stable_active) + len(self.stable_inactive)

    def to_dict(self) -> dict[str, Any]:
        """The facts as a JSON-serialisable dict of plain lists, numbers and strings (the ``--json`` form)."""
        return {
            "regions": self.regions,
            "patterns": list(self.patterns),
            "hidden_sizes": list(self.hidden_sizes),
            "neurons": self.neurons,
            "stable_neurons": self.stable_neurons,
            "stable_active": [list(x) for x in self.stable_active],
            "stable_inactive": [list(x) for x in self.stable_inactive],
            "lipschitz": self.lipschitz,
            "lipschitz_region": self.lipschitz_region,
            "lipschitz_gradient": self.lipschitz_gradient.tolist(),
            "vertex_range": [self.vertex_min, self.vertex_max],
            "vertex_min_point": self.vertex_min_point.tolist(),
            "vertex_max_point": self.vertex_max_point.tolist(),
            "seconds": self.seconds,
        }


def network_facts(net: ReluNetwork, lower: Sequence[float] | np.ndarray, upper: Sequence[float] | np.ndarray,
                  *, regions: Sequence[Region] | None = None,
                  progress: Callable[[float], None] | None = None) -> NetworkFacts:
    """Regions, stable neurons, exact Lipschitz constant and vertex range of ``net`` over a box.

    ``progress``, when given (and ``regions`` is not), is called as ``progress(fraction)`` while
    the regions are enumerated: ``(k + cells done / cells of layer k) / hidden layers`` after each
    cell of hidden layer ``k`` (0-based) is subdivided, never decreasing, then 1.0. It changes
    nothing computed.

    A neuron is stable when its phase is the same on every full-dimensional region (a neuron whose
    pre-activation is identically zero on a region counts as inactive there, the contract's
    convention); the regions cover the box up to a set of measure zero, so this is exact.

    Raises
    ------
    InputError
        If the box has no full-dimensional region (an empty interior).
    """
    from verify.regions import enumerate_regions

    t0 = time.perf_counter()
    layers = max(1, len(net.hidden_sizes))
    report = None if progress is None else (lambda k, done, total: progress((k + done / max(total, 1)) / layers))
    regs = list(enumerate_regions(net, lower, upper, progress=report) if regions is None else regions)
    if progress is not None and regions is None:
        progress(1.0)
    if not regs:
        raise InputError("workspace: the box has an empty interior (no full-dimensional region)")
    pats = np.array([r.pattern for r in regs], dtype=bool)
    sizes = net.hidden_sizes
    index = [(k, j) for k, w in enumerate(sizes) for j in range(w)]
    act = tuple(index[i] for i in np.flatnonzero(pats.all(axis=0))) if pats.size else ()
    dead = tuple(index[i] for i in np.flatnonzero(~pats.any(axis=0))) if pats.size else ()
    norms = np.array([float(np.linalg.norm(r.c)) for r in regs])
    k = int(np.argmax(norms))
    vmin, vmax = math.inf, -math.inf
    pmin = pmax = np.zeros(net.n_inputs)
    for r in regs:
        V = r.vertices
        vals = V @ r.c + r.c0
        i, j = int(np.argmin(vals)), int(np.argmax(vals))
        if vals[i] < vmin:
            vmin, pmin = float(vals[i]), V[i]
        if vals[j] > vmax:
            vmax, pmax = float(vals[j]), V[j]
    return NetworkFacts(
        regions=len(regs), patterns=tuple(_pattern_str(r.pattern) for r in regs), hidden_sizes=tuple(sizes),
        stable_active=act, stable_inactive=dead, lipschitz=float(norms[k]), lipschitz_region=k,
        lipschitz_gradient=regs[k].c, vertex_min=vmin, vertex_max=vmax, vertex_min_point=pmin,
        vertex_max_point=pmax, seconds=time.perf_counter() - t0,
    )
