"""The paper's estimate of epsilon: the largest error ``|phi_u/u_scale - N|`` on a uniform grid.

Kept as the direct baseline the certified bound (:mod:`verify.epsilon.certify`) is compared with.
It is a *lower* estimate of the sup, never a bound: a grid can miss the maximum between its points.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from verify.epsilon.enclosure import BoxEvaluator
from verify.epsilon.inputs import check_pair, resolve_box
from verify.epsilon.numbers import ExactNumber
from verify.epsilon.results import GridEstimate
from verify.errors import InputError
from verify.network.core import ReluNetwork

if TYPE_CHECKING:  # pragma: no cover
    from verify.model.model import FlatModel

__all__ = ["grid_estimate"]


def grid_estimate(
    model: FlatModel,
    net: ReluNetwork,
    points: int | Sequence[int],
    *,
    lower: Sequence[ExactNumber] | None = None,
    upper: Sequence[ExactNumber] | None = None,
    centred: bool = False,
    chunk: int = 250000,
) -> GridEstimate:
    """The largest error on a uniform tensor grid, as the paper estimates epsilon: a *lower*
    estimate of the sup, never a bound.

    Parameters
    ----------
    model, net
        The model and its network.
    points
        Grid points per input (one number for all, or one per input), at least 2.
    lower, upper
        The box (default: the workspace).
    centred
        False (default): ``points`` equally spaced points per input, endpoints included
        (``linspace``). True: the centres of ``points`` equal cells per input (no boundary point).
    chunk
        Points evaluated per batch (memory).

    Returns
    -------
    GridEstimate
        The largest sampled error (floating point), where it is attained, and the grid.

    Raises
    ------
    InputError, DimensionError
        A network that does not match the model, a malformed box or ``points``.
    """
    check_pair(model, net)
    lo, hi = resolve_box(model, lower, upper)
    d = len(lo)
    counts_in = [points] * d if isinstance(points, (int, np.integer)) else list(points)
    if len(counts_in) != d or any(isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < (1 if centred else 2) for n in counts_in):
        raise InputError(f"points: expected an integer >= {1 if centred else 2} or {d} of them, found {points!r}")
    ev = BoxEvaluator(model, net)
    axes = []
    for (a, b), n in zip(zip(lo, hi), counts_in):
        fa, fb = float(a), float(b)
        if centred:
            axes.append(fa + (np.arange(int(n)) + 0.5) * (fb - fa) / int(n))
        else:
            axes.append(np.linspace(fa, fb, int(n)))
    counts = tuple(len(x) for x in axes)
    total = int(np.prod(counts))
    best, best_pt = -1.0, axes and np.array([ax[0] for ax in axes])
    for start in range(0, total, chunk):
        flat = np.arange(start, min(total, start + chunk))
        ids = np.unravel_index(flat, counts)
        X = np.column_stack([ax[i] for ax, i in zip(axes, ids)])
        e = np.abs(ev.error_np(X))
        e = np.where(np.isfinite(e), e, -1.0)
        k = int(np.argmax(e))
        if e[k] > best:
            best, best_pt = float(e[k]), X[k]
    spacing = max(float(b - a) / (n if centred else n - 1) for (a, b), n in zip(zip(lo, hi), counts))
    return GridEstimate(best, tuple(float(v) for v in best_pt), spacing, counts)
