r"""The level by per-region QPs (the paper's eq:manyQPs).

One convex QP per candidate piece :math:`\{z : G T z \le h,\ \pm(c^\top T z + c_0) \ge \beta\}`
of every activation region (HiGHS through :mod:`verify.solvers.qp`), pieces sorted by the
closed-form bound of their half-space alone (:func:`halfspace_lb`) and skipped once that bound
reaches the incumbent (a half-space contains the piece, so its minimum is a lower bound).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from verify.errors import SolverError
from verify.level.problem import LevelProblem
from verify.level.result import LevelResult, best_face, check_origin, finish
from verify.numeric import tolerances as tol

if TYPE_CHECKING:
    from verify.regions import Region

__all__ = ["halfspace_lb", "level_qp"]


def halfspace_lb(a: np.ndarray, b: float, Pinv: np.ndarray) -> float:
    """``min z'Pz`` s.t. ``a'z >= b`` (0 when b <= 0, inf when a = 0 and b > 0).

    Parameters
    ----------
    a, b
        The half-space.
    Pinv
        The inverse of ``P``.

    Returns
    -------
    float
    """
    if b <= 0:
        return 0.0
    q = float(a @ Pinv @ a)
    return math.inf if q <= 0 else b * b / q


def level_qp(problem: LevelProblem, *, regions: Sequence[Region] | None = None,
             prune_rtol: float = tol.LEVEL_PRUNE_RTOL) -> LevelResult:
    """The level by per-region QPs over the enumerated activation regions (eq:manyQPs).

    Parameters
    ----------
    problem
        The level problem.
    regions
        The activation regions on the workspace (default: :func:`verify.regions.enumerate_regions`).
    prune_rtol
        A piece whose half-space bound is within this (relative) of the incumbent is skipped.

    Returns
    -------
    LevelResult
        ``method='qp'``.

    Raises
    ------
    SolverError
        A QP ended other than optimal or infeasible.
    """
    from verify.regions import enumerate_regions
    from verify.solvers.qp import solve_qp

    t0 = time.perf_counter()
    check_origin(problem)
    if regions is None:
        regions = enumerate_regions(problem.network, problem.lower, problem.upper)
    T, P, beta = problem.T, problem.P, problem.bound
    Pinv = np.linalg.inv(P)
    best_val, best_z, best_active = best_face(problem)
    cands = []
    for k, reg in enumerate(regions):
        c = np.asarray(reg.c, dtype=float)
        c0 = float(reg.c0)
        for sgn in (1.0, -1.0):
            a = sgn * (c @ T)
            rhs = beta - sgn * c0
            cands.append((halfspace_lb(a, rhs, Pinv), k, sgn, a, rhs))
    cands.sort(key=lambda t: t[0])
    n_qp = 0
    for lb, k, sgn, a, rhs in cands:
        if lb >= best_val * (1 - prune_rtol):
            break
        reg = regions[k]
        G = np.asarray(reg.polytope.A, dtype=float) @ T
        h = np.asarray(reg.polytope.b, dtype=float)
        Arows = np.vstack([G, a[None, :]])
        rl = np.concatenate([np.full(len(h), -np.inf), [rhs]])
        ru = np.concatenate([h, [np.inf]])
        res = solve_qp(Arows, rl, ru, Q=2 * P)
        n_qp += 1
        if res.status == "infeasible":
            continue
        if res.status != "optimal" or res.x is None:
            raise SolverError(f"level: QP of region {k} ended with status {res.status}")
        if res.value < best_val:
            best_val, best_z = res.value, res.x
            best_active = {"kind": "network", "sign": int(sgn), "region": k,
                           "pattern": "".join("1" if s else "0" for s in reg.pattern)}
    return finish(problem, best_val, best_z, best_active, "qp", t0,
                   {"regions": len(regions), "pieces": len(cands), "qps": n_qp})
