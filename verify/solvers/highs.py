"""HiGHS through Pyomo: solve a Pyomo model (MILP or LP) exactly (gap 0).

Nothing in here raises on an infeasible, unbounded or time-limited problem: those are normal
outcomes, reported in the ``status`` of a frozen result. Statuses are read from the solver's
termination condition, never inferred from an exception. (LPs through highspy directly, many
objectives on one loaded model, are :class:`verify.solvers.lp.HighsLP`.)

* :func:`solve_model` -- a Pyomo model (MILP or LP) through Pyomo's ``appsi_highs`` interface,
  with ``mip_rel_gap`` and ``mip_abs_gap`` set explicitly, ``load_solution`` off, an optional
  MIP start, the incumbent, and the proven dual bound (``mip_dual_bound``). (The newer
  ``pyomo.contrib.solver`` ``highs`` interface solves the same models and reports the same bound,
  but takes no MIP start, which :func:`verify.encoding.extremes.network_extreme` uses.)
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from verify.errors import InputError
from verify.numeric import tolerances as tol
from verify.numeric.arrays import readonly_or_none
from verify.solvers.options import check_limit, check_nonneg

logger = logging.getLogger(__name__)

Status = Literal["optimal", "infeasible", "unbounded", "time_limit", "node_limit", "error"]
#: Every status a solve can end with. Only ``'optimal'`` means the value is proven (to the gap).
STATUSES: tuple[str, ...] = ("optimal", "infeasible", "unbounded", "time_limit", "node_limit", "error")


# ------------------------------------------------------------------------------------------------
# Pyomo models
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class SolveResult:
    """Outcome of one solve, as plain data (no solver object).

    Attributes
    ----------
    status
        ``'optimal'`` (proven to the gaps given, 0 by default), ``'infeasible'`` (proven),
        ``'unbounded'``, ``'time_limit'``, ``'node_limit'`` (node/iteration/solution limit) or
        ``'error'`` (anything else, including "infeasible or unbounded").
    value
        Objective value of the incumbent (``None`` if there is none).
    bound
        The solver's proven dual bound: a lower bound of the minimum (an upper bound of the
        maximum). Valid also on a time limit. ``None`` if the solver proved nothing.
    point
        Values of the requested variables at the incumbent (``None`` without an incumbent).
    time
        Wall-clock seconds spent in the solver call (model transfer included).
    sense
        ``'min'`` or ``'max'``.
    message
        The solver's termination condition, verbatim.
    nodes, iterations
        Branch-and-bound nodes and simplex iterations (deterministic work measures; ``None`` if
        not reported).
    """

    status: Status
    value: float | None
    bound: float | None
    point: np.ndarray | None
    time: float
    sense: Literal["min", "max"] = "min"
    message: str = ""
    nodes: int | None = None
    iterations: int | None = None

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise InputError(f"status: expected one of {STATUSES}, found {self.status!r}")
        object.__setattr__(self, "point", readonly_or_none(self.point))

    @property
    def optimal(self) -> bool:
        """Whether the status is ``'optimal'``."""
        return self.status == "optimal"

    @property
    def gap(self) -> float | None:
        """``|value - bound|``, or ``None`` if either is missing."""
        if self.value is None or self.bound is None:
            return None
        return abs(self.value - self.bound)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, SolveResult) and self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]

    def to_dict(self) -> dict[str, Any]:
        """The result as JSON-ready data (the point as a list)."""
        return {
            "status": self.status,
            "value": self.value,
            "bound": self.bound,
            "point": None if self.point is None else self.point.tolist(),
            "time": self.time,
            "sense": self.sense,
            "message": self.message,
            "nodes": self.nodes,
            "iterations": self.iterations,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SolveResult:
        """The inverse of :meth:`to_dict`."""
        pt = d.get("point")
        return cls(
            status=d["status"],
            value=d.get("value"),
            bound=d.get("bound"),
            point=None if pt is None else np.asarray(pt, dtype=float),
            time=float(d.get("time", 0.0)),
            sense=d.get("sense", "min"),
            message=d.get("message", ""),
            nodes=d.get("nodes"),
            iterations=d.get("iterations"),
        )


def _termination_status(tc: Any) -> Status:
    from pyomo.contrib.appsi.base import TerminationCondition as TC

    if tc == TC.optimal:
        return "optimal"
    if tc == TC.infeasible:
        return "infeasible"
    if tc == TC.unbounded:
        return "unbounded"
    if tc == TC.maxTimeLimit:
        return "time_limit"
    if tc == TC.maxIterations:
        return "node_limit"
    return "error"  # infeasibleOrUnbounded, objectiveLimit, interrupted, unknown, error...


def _finite_or_none(v: Any) -> float | None:
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def _var_value(v: Any, vals: Any) -> float:
    """A variable's incumbent value; one the model never uses is free: any value in its bounds."""
    if v in vals:
        return float(vals[v])
    if v.fixed and v.value is not None:
        return float(v.value)
    lb = -math.inf if v.lb is None else float(v.lb)
    ub = math.inf if v.ub is None else float(v.ub)
    return float(min(max(0.0, lb), ub))


def _work(opt: Any) -> tuple[int | None, int | None]:
    """Nodes and simplex iterations of the last run (diagnostics only; None if unavailable)."""
    try:
        info = opt._solver_model.getInfo()  # appsi exposes no public accessor for these
        nodes, iters = int(info.mip_node_count), int(info.simplex_iteration_count)
    except Exception:  # noqa: BLE001 - purely informative
        return None, None
    return (nodes if nodes >= 0 else None), iters


def solve_model(
    model: Any,
    *,
    point_vars: Sequence[Any] | None = None,
    time_limit: float | None = None,
    node_limit: int | None = None,
    warmstart: bool = False,
    mip_rel_gap: float = tol.MIP_REL_GAP,
    mip_abs_gap: float = tol.MIP_ABS_GAP,
    feasibility_tol: float = tol.LP_FEASIBILITY_TOL,
    mip_feasibility_tol: float = tol.MIP_FEASIBILITY_TOL,
) -> SolveResult:
    """Solve a Pyomo model with HiGHS and report the outcome as plain data.

    Uses Pyomo's ``appsi_highs`` interface (``pyomo.contrib.appsi.solvers.Highs``): it returns the
    MIP dual bound (``best_objective_bound``, HiGHS ``mip_dual_bound``) and accepts a MIP start.
    ``load_solution`` is off; the termination condition is read explicitly, so an infeasible model
    is an outcome (``status='infeasible'``), never an exception.

    Parameters
    ----------
    model
        A Pyomo model (or block) with exactly one active objective; linear constraints and
        objective (HiGHS solves LPs and MILPs; this wrapper is not for QPs).
    point_vars
        Variables whose incumbent values make up ``point`` (in this order).
    time_limit
        Seconds; ``None`` for no limit. On the limit the status is ``'time_limit'``, never
        ``'optimal'``, and ``bound`` is still the proven dual bound of a MILP (``None`` for an LP:
        a primal value at a limit proves nothing).
    node_limit
        Branch-and-bound nodes (``mip_max_nodes``); ``None`` for no limit.
    warmstart
        Pass the values currently set on the model's variables to HiGHS as a MIP start (a
        feasible start lets it prune from the first node; an infeasible one is ignored by HiGHS).
    mip_rel_gap, mip_abs_gap
        Passed explicitly (HiGHS defaults to 1e-4 and 1e-6, which are not proofs).
    feasibility_tol, mip_feasibility_tol
        HiGHS ``primal_feasibility_tolerance`` and ``mip_feasibility_tolerance``.

    Returns
    -------
    SolveResult
    """
    import pyomo.environ as pyo
    from pyomo.contrib.appsi.solvers import Highs

    time_limit = check_limit("time_limit", time_limit)
    if node_limit is not None and (isinstance(node_limit, bool) or not isinstance(node_limit, int) or node_limit < 1):
        raise InputError(f"node_limit: expected a positive integer or None, found {node_limit!r}")
    if not isinstance(warmstart, bool):
        raise InputError(f"warmstart: expected True or False, found {warmstart!r}")
    mip_rel_gap = check_nonneg("mip_rel_gap", mip_rel_gap)
    mip_abs_gap = check_nonneg("mip_abs_gap", mip_abs_gap)
    feasibility_tol = check_nonneg("feasibility_tol", feasibility_tol)
    mip_feasibility_tol = check_nonneg("mip_feasibility_tol", mip_feasibility_tol)

    objectives = list(model.component_data_objects(pyo.Objective, active=True, descend_into=True))
    if len(objectives) != 1:
        raise InputError(f"model: expected exactly one active objective, found {len(objectives)}")
    sense: Literal["min", "max"] = "max" if objectives[0].sense == pyo.maximize else "min"
    is_mip = any(
        v.is_integer() and not v.fixed for v in model.component_data_objects(pyo.Var, descend_into=True)
    )

    options: dict[str, Any] = {
        "mip_rel_gap": mip_rel_gap,
        "mip_abs_gap": mip_abs_gap,
        "primal_feasibility_tolerance": feasibility_tol,
        "mip_feasibility_tolerance": mip_feasibility_tol,
    }
    if node_limit is not None:
        options["mip_max_nodes"] = node_limit
    from verify.solvers.factory import silence_banner

    silence_banner()  # appsi builds its own highspy.Highs: its first one must not print
    opt = Highs()
    opt.config.load_solution = False
    opt.config.time_limit = time_limit
    opt.config.warmstart = warmstart
    opt.highs_options.update(options)
    t0 = time.perf_counter()
    try:
        res = opt.solve(model)
    except Exception as exc:  # noqa: BLE001 - a solver failing to run is an 'error' outcome, not a verdict
        logger.warning("HiGHS failed: %s", exc)
        return SolveResult("error", None, None, None, time.perf_counter() - t0, sense, f"exception: {exc}")
    elapsed = time.perf_counter() - t0

    status = _termination_status(res.termination_condition)
    value = _finite_or_none(res.best_feasible_objective)
    bound = _finite_or_none(res.best_objective_bound)
    if status != "optimal" and not is_mip:
        bound = None  # appsi reports an LP's primal value as its bound: no proof unless optimal
    if status in ("infeasible", "unbounded", "error"):
        bound = None
    point = None
    if value is not None and point_vars is not None:
        vals = res.solution_loader.get_primals()  # every variable the solver saw
        point = np.array([_var_value(v, vals) for v in point_vars])
    nodes, iters = _work(opt)
    logger.debug("HiGHS %s: value=%s bound=%s (%.3fs, %s nodes)", status, value, bound, elapsed, nodes)
    return SolveResult(status, value, bound, point, elapsed, sense, str(res.termination_condition), nodes, iters)
