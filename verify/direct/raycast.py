r"""Ray casting: an upper estimate of the exact-constraint limit (:func:`ray_cast_limit`).

For directions d on the P-sphere, the first t where :math:`|\phi_u(t d, K t d)| = \bar u`; the
minimum of :math:`t^2` is an *upper* estimate of the largest admissible level, and the ray point
pushed slightly outward and re-evaluated rigorously at high precision (:func:`refuting_point`)
refutes every level above its :math:`z'Pz`.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg
import scipy.optimize

from verify.direct.enclosure import DirectProblem
from verify.direct.results import Counterexample, RayCastResult
from verify.errors import IllPosedError, InputError, SolverError
from verify.numeric import tolerances as tol

if TYPE_CHECKING:  # pragma: no cover
    from verify.gains import Gain
    from verify.model import FlatModel

__all__ = ["RAY_DIRECTIONS", "RAY_GRID", "RAY_T_MAX", "ray_cast_limit", "refuting_point"]

logger = logging.getLogger(__name__)


#: Default number of ray directions and the ray length scanned (in units of the P-norm, so levels
#: up to RAY_T_MAX**2), with the scan's grid points. A violation thinner than the grid step can be
#: missed, which only makes the estimate larger (it stays an upper estimate).
RAY_DIRECTIONS = 4096
RAY_T_MAX = 10.0
RAY_GRID = 400


def _first_crossing(D: DirectProblem, dirs: np.ndarray, t_max: float, grid: int) -> np.ndarray:
    """First t in (0, t_max] with a violation along each direction (inf if none), refined by
    bisection between the grid points; returned on the violating side."""
    N, n = dirs.shape
    ts = np.linspace(0.0, t_max, grid + 1)[1:]
    first = np.full(N, np.inf)
    chunk = max(1, 200_000 // grid)
    for s in range(0, N, chunk):
        d = dirs[s:s + chunk]
        bad = D.violated_float((ts[None, :, None] * d[:, None, :]).reshape(-1, n)).reshape(len(d), grid)
        anyb = bad.any(axis=1)
        first[s:s + chunk] = np.where(anyb, ts[np.argmax(bad, axis=1)], np.inf)
    found = np.isfinite(first)
    hi = first[found]
    lo = hi - t_max / grid
    d = dirs[found]
    for _ in range(64):
        mid = 0.5 * (lo + hi)
        bad = D.violated_float(mid[:, None] * d)
        hi = np.where(bad, mid, hi)
        lo = np.where(bad, lo, mid)
        if np.all(hi - lo <= 4 * np.finfo(float).eps * hi):
            break
    out = np.full(N, np.inf)
    out[found] = hi
    return out


def ray_cast_limit(
    model: FlatModel,
    gain: Gain,
    *,
    directions: int = RAY_DIRECTIONS,
    seed: int = 0,
    t_max: float = RAY_T_MAX,
    grid: int = RAY_GRID,
    refine: bool = True,
) -> RayCastResult:
    """Upper estimate of the exact-constraint limit by casting rays on the P-sphere.

    For each direction d (d'Pd = 1, uniform in the Cholesky coordinates), the smallest t with
    |phi_u(t d, K t d)| = u_bar (or phi_u undefined) is found by a grid scan and bisection in floats;
    min t^2 over the directions is an upper estimate of the largest level c with E(P, c) admissible
    (every crossing is a boundary point of the admissible set at level t^2). With ``refine``, the best
    directions are improved by Nelder-Mead over the sphere.

    Parameters
    ----------
    model, gain
        The flat model and the gain.
    directions
        Number of random directions (>= 1).
    seed
        Seed of the direction sampler.
    t_max, grid
        Scanned ray length (P-norm units) and grid points of the scan.
    refine
        Locally minimise the crossing over the direction, from the best sampled directions.

    Raises
    ------
    IllPosedError
        If no direction crosses within ``t_max`` (enlarge it), or the origin itself violates.
    """
    t0 = time.perf_counter()
    if not (isinstance(directions, int) and directions >= 1):
        raise InputError(f"directions: expected an integer >= 1, found {directions!r}")
    if not (math.isfinite(t_max) and t_max > 0):
        raise InputError(f"t_max: expected a positive number, found {t_max!r}")
    if not (isinstance(grid, int) and grid >= 2):
        raise InputError(f"grid: expected an integer >= 2, found {grid!r}")
    D = DirectProblem(model, gain)
    n = D.n
    if D.violated_float(np.zeros((1, n)))[0]:
        raise IllPosedError("ray casting: the origin itself violates |phi_u(0, 0)| <= u_bar")
    rng = np.random.default_rng(seed)
    S = rng.normal(size=(directions, n))
    S /= np.linalg.norm(S, axis=1)[:, None]

    def to_z(Srows: np.ndarray) -> np.ndarray:
        return scipy.linalg.solve_triangular(D.cholesky, Srows.T, trans="T", lower=True).T

    dirs = to_z(S)
    t = _first_crossing(D, dirs, t_max, grid)
    crossings = int(np.isfinite(t).sum())
    if crossings == 0:
        raise IllPosedError(f"ray casting: no direction crosses |phi_u| = u_bar within t = {t_max} (levels up to "
                            f"{t_max ** 2:g}); enlarge t_max")
    k = int(np.argmin(t))
    best_t, best_s = float(t[k]), S[k]
    sampled = best_t ** 2
    if refine:
        def f(s: np.ndarray) -> float:
            nrm = float(np.linalg.norm(s))
            if nrm == 0:
                return math.inf
            tt = _first_crossing(D, to_z((s / nrm)[None, :]), t_max, grid)[0]
            return float(tt)

        starts = [S[j] for j in np.argsort(t)[: min(3, crossings)]]
        for s0 in starts:
            res = scipy.optimize.minimize(f, s0, method="Nelder-Mead",
                                          options={"xatol": 1e-9, "fatol": 1e-12, "maxiter": 600})
            if math.isfinite(res.fun) and res.fun < best_t:
                best_t, best_s = float(res.fun), res.x / np.linalg.norm(res.x)
    point = best_t * to_z(best_s[None, :])[0]
    limit = float(point @ D.P @ point)
    out = RayCastResult(limit=limit, point=point, directions=directions, crossings=crossings, refined=refine,
                        sampled_limit=sampled, seed=seed, seconds=time.perf_counter() - t0)
    logger.info("ray casting: limit %.10g (sampled %.10g) from %d directions, %.2f s", limit, sampled, directions,
                out.seconds)
    return out


def refuting_point(D: DirectProblem, ray: RayCastResult, *,
                   push: Sequence[float] = tol.DIRECT_RAY_PUSH) -> Counterexample:
    """The ray point pushed outward (by the relative factors ``push``, in turn) until it is a proven
    counterexample.

    Raises
    ------
    SolverError
        No push gives a proven counterexample.
    """
    for eta in push:
        cx = D.counterexample(ray.point * (1.0 + eta))
        if cx is not None:
            return cx
    raise SolverError("direct: the ray-cast boundary point could not be turned into a proven counterexample")
