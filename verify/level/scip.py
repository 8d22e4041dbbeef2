r"""SCIP cross-check of the invariant level: the MIQP of eq:InvarianceMIQP solved by SCIP.

An optional, independent third route to the level of :mod:`verify.level` (its ``qp`` method uses
the region enumeration, its ``miqp`` method a hand-written branch and bound over HiGHS QPs). Here
the network is the big-M Pyomo block of :func:`verify.encoding.bigm.add_network_block` and the
whole problem (:func:`verify.encoding.bigm.epigraph_model`) goes to SCIP (:func:`verify.solvers.scip.solve_scip`). For each sign
:math:`s = \pm 1`

.. math::
    \min_{z, t}\ t \quad\text{s.t.}\quad t \ge z^\top P z,\qquad
    x = T z,\ l \le x \le u,\qquad y = N(x)\ \text{(big-M)},\qquad s\,y \ge \beta,

with :math:`\beta = \bar u / u_{scale} - \epsilon`, the quadratic epigraph as a (convex) quadratic
constraint, and :math:`z` boxed by :math:`|z_i| \le \sqrt{c_f (P^{-1})_{ii}}`, where :math:`c_f`
is the best workspace face (in closed form, :func:`verify.level.result.workspace_faces`): a network point
below :math:`c_f` lies in that box, and one above it does not change the level. The level is the
minimum of the two solves and the faces.

SCIP's answer is a floating-point one (its objective can sit about 1e-8 below the true minimum,
STACK_NOTES.md). The result reports both the primal (incumbent) and the dual bound of each solve;
``level`` is the *dual* bound minus :data:`SCIP_BOUND_MARGIN` (relative), the value to use where
soundness matters. Options: ``numerics/feastol = 1e-9``, ``limits/gap = 0``. Any termination but
optimal or proven infeasible raises :class:`verify.errors.SolverError`.

pyscipopt is an optional dependency (extra ``scip``); without it :func:`level_scip` raises
:class:`ImportError` with the install command.
"""

from __future__ import annotations

import logging
import math
import time
from typing import Any

import numpy as np

from verify.errors import InputError, SolverError
from verify.bounds.interval import interval_bounds
from verify.bounds.types import NeuronBounds
from verify.encoding.bigm import epigraph_model
from verify.level.problem import LevelProblem
from verify.level.result import LevelResult, best_face, check_origin, finish
from verify.solvers.scip import require_scip, scip_available, solve_scip

logger = logging.getLogger(__name__)

__all__ = ["SCIP_BOUND_MARGIN", "SCIP_FEASTOL", "level_scip", "scip_available"]

#: Relative margin taken off SCIP's dual bound (times |bound|; the objective is scaled to about 1,
#: see RESCALE_BELOW). Larger is safer: SCIP's bound is computed in floating point with the
#: feasibility tolerance SCIP_FEASTOL.
SCIP_BOUND_MARGIN = 1e-9
#: SCIP ``numerics/feastol`` (default 1e-6). Smaller is safer (a big-M row violated by the
#: tolerance lets the solver "find" points slightly inside the bound).
SCIP_FEASTOL = 1e-9

#: SCIP's tolerances are absolute for values below 1, so the objective is scaled to be about 1 at
#: the optimum (t >= z'(P/s)z): first by the best face, and when the optimum comes out below
#: this fraction of the scale, solved again scaled by that optimum. Smaller solves again less often.
RESCALE_BELOW = 0.1


def _solve_sign(problem: LevelProblem, sgn: float, half: np.ndarray | None, bounds: NeuronBounds,
                time_limit: float | None, scale: float) -> dict[str, Any]:
    """One SCIP solve for the sign ``sgn``; a dict with status, primal, dual and the point."""
    model, z = epigraph_model(problem.network, bounds, problem.T, problem.P / scale, half,
                              sign=sgn, beta=problem.bound)
    res = solve_scip(model, point_vars=z, time_limit=time_limit, feastol=SCIP_FEASTOL)
    out: dict[str, Any] = {"sign": int(sgn), "seconds": res.time, "termination": res.message, "nodes": res.nodes}
    if res.status == "infeasible":
        out.update(status="infeasible", primal=math.inf, dual=math.inf, z=None)
        return out
    if res.status != "optimal" or res.value is None or res.bound is None or res.point is None:
        raise SolverError(f"level (scip): the solve for sign {int(sgn):+d} ended with {res.message} "
                          f"(incumbent {res.value}, bound {res.bound}); the level is not proven")
    out.update(status="optimal", primal=float(scale * res.value), dual=float(scale * res.bound),
               z=np.array(res.point))
    return out


def level_scip(problem: LevelProblem, *, time_limit: float | None = None) -> LevelResult:
    """The level by SCIP on the big-M MIQP (module docstring): a cross-check of :func:`verify.level.qp.level_qp`.

    Parameters
    ----------
    problem
        The level problem.
    time_limit
        Seconds per SCIP solve (two solves, one per sign); ``None`` for none. Reaching it raises
        :class:`SolverError` (a time limit is never a level).

    Returns
    -------
    LevelResult
        ``method='scip'``; ``level`` is min(best face, dual bound minus the margin) over both
        signs; ``stats`` holds per sign ``primal`` (incumbent), ``dual`` (bound), status, nodes
        and seconds, and ``primal_level``, the minimum of the faces and the incumbents.

    Raises
    ------
    ImportError
        pyscipopt is not installed (the message says how to install it).
    SolverError
        A solve ended other than optimal or proven infeasible.
    """
    require_scip()  # fail early, with the install hint, when SCIP is missing
    if time_limit is not None and (isinstance(time_limit, bool) or not isinstance(time_limit, (int, float))
                                   or not time_limit > 0):
        raise InputError(f"time_limit: expected a positive number or None, found {time_limit!r}")
    t0 = time.perf_counter()
    check_origin(problem)
    face_val, face_z, face_active = best_face(problem)
    half = None
    if math.isfinite(face_val):
        half = np.sqrt(face_val * np.diag(np.linalg.inv(problem.P))) * (1 + 1e-9) + 1e-12
    bounds = interval_bounds(problem.network, problem.lower, problem.upper)
    scale = face_val if math.isfinite(face_val) and face_val > 0 else 1.0
    solves = []
    for sgn in (1.0, -1.0):
        s = _solve_sign(problem, sgn, half, bounds, time_limit, scale)
        if s["status"] == "optimal" and 0 < s["primal"] < RESCALE_BELOW * scale:
            s = _solve_sign(problem, sgn, half, bounds, time_limit, s["primal"])
        solves.append(s)
    best_val, best_z, best_active = face_val, face_z, face_active
    primal_level = face_val
    for s in solves:
        if s["status"] != "optimal":
            continue
        safe = s["dual"] - SCIP_BOUND_MARGIN * abs(s["dual"])
        primal_level = float(min(primal_level, s["primal"]))
        if safe < best_val:
            best_val, best_z = safe, s["z"]
            best_active = {"kind": "network", "sign": s["sign"]}
    stats: dict[str, Any] = {
        "primal_level": primal_level,
        "solves": [{k: v for k, v in s.items() if k != "z"} for s in solves],
        "binaries": int(bounds.n_unstable),
        "margin": SCIP_BOUND_MARGIN,
    }
    logger.debug("level (scip): %.12g (primal %.12g)", best_val, primal_level)
    return finish(problem, best_val, best_z, best_active, "scip", t0, stats)
