"""SCIP through Pyomo's ``scip_direct`` interface (pyscipopt, an optional dependency).

Used for the independent MIQP cross-check of the level (:mod:`verify.level.scip`): SCIP solves
convex quadratic constraints with binaries, which HiGHS cannot. pyscipopt is imported lazily,
only here; without it :func:`require_scip` raises :class:`ImportError` with the install command.
The outcome is a plain :class:`verify.solvers.highs.SolveResult` read from the termination
condition (``load_solutions`` off, no exception on a non-optimal result).
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from verify.solvers.highs import SolveResult, Status

__all__ = ["INSTALL_HINT", "require_scip", "scip_available", "solve_scip"]

#: How to install the optional SCIP dependency (appended to every "not installed" message).
INSTALL_HINT = "the SCIP cross-check needs pyscipopt: pip install 'flatcert[scip]' (or pip install pyscipopt)"


def require_scip() -> Any:
    """Pyomo's ``scip_direct`` solver object, or :class:`ImportError` with the install hint.

    Returns
    -------
    object
        The Pyomo solver (kept inside :mod:`verify.solvers`; callers use :func:`solve_scip`).

    Raises
    ------
    ImportError
        pyscipopt is missing or Pyomo does not find it.
    """
    try:
        import pyscipopt  # noqa: F401
    except ImportError as exc:
        raise ImportError(INSTALL_HINT) from exc
    import pyomo.environ  # noqa: F401 - registers the solver plugins with the factory
    from pyomo.contrib.solver.common.factory import SolverFactory

    opt = SolverFactory("scip_direct")
    if not opt.available():
        raise ImportError(f"{INSTALL_HINT} (Pyomo's scip_direct reports {opt.available()})")
    return opt


def scip_available() -> bool:
    """Whether pyscipopt imports and Pyomo's ``scip_direct`` interface finds it.

    Returns
    -------
    bool
    """
    try:
        require_scip()
    except ImportError:
        return False
    return True


def _int_or_none(info: Mapping[str, Any] | None, key: str) -> int | None:
    try:
        return int(info[key])  # type: ignore[index]
    except (KeyError, TypeError, ValueError):
        return None


def solve_scip(
    model: Any,
    *,
    point_vars: Sequence[Any],
    time_limit: float | None = None,
    feastol: float,
) -> SolveResult:
    """Solve a Pyomo model (minimisation) with SCIP, gaps 0, and report the outcome as plain data.

    Parameters
    ----------
    model
        A Pyomo model with one active objective (minimised).
    point_vars
        Variables whose incumbent values make up ``point``.
    time_limit
        Seconds; ``None`` for none.
    feastol
        SCIP ``numerics/feastol`` (smaller is safer).

    Returns
    -------
    SolveResult
        ``status`` ``'optimal'`` (converged, gap 0), ``'infeasible'`` (proven), ``'time_limit'``,
        ``'node_limit'`` or ``'error'``; ``value`` the incumbent, ``bound`` SCIP's dual bound,
        ``message`` the termination condition, ``nodes`` SCIP's node count.

    Raises
    ------
    ImportError
        SCIP is not available.
    """
    from pyomo.contrib.solver.common.results import TerminationCondition as TC

    opt = require_scip()
    t0 = time.perf_counter()
    res = opt.solve(model, load_solutions=False, raise_exception_on_nonoptimal_result=False,
                    time_limit=time_limit, rel_gap=0.0, abs_gap=0.0,
                    solver_options={"numerics/feastol": feastol})
    elapsed = time.perf_counter() - t0
    tc = res.termination_condition
    status: Status
    if tc == TC.provenInfeasible:
        status = "infeasible"
    elif tc == TC.convergenceCriteriaSatisfied:
        status = "optimal"
    elif tc == TC.maxTimeLimit:
        status = "time_limit"
    elif tc == TC.iterationLimit:
        status = "node_limit"
    else:
        status = "error"
    value = None if res.incumbent_objective is None else float(res.incumbent_objective)
    bound = None if res.objective_bound is None else float(res.objective_bound)
    point = None
    if status == "optimal" and value is not None:
        vals = res.solution_loader.get_vars(list(point_vars))
        point = np.array([float(vals[v]) for v in point_vars])
    return SolveResult(status, value, bound, point, elapsed, "min", str(tc), _int_or_none(res.extra_info, "NNodes"))
