"""HiGHS wrappers: solve a Pyomo model exactly (gap 0), and many small LPs through highspy.

Nothing in here raises on an infeasible, unbounded or time-limited problem: those are normal
outcomes, reported in the ``status`` of a frozen result. Statuses are read from the solver's
termination condition, never inferred from an exception.

Two entry points:

* :func:`solve_model` -- a Pyomo model (MILP or LP) through Pyomo's ``appsi_highs`` interface,
  with ``mip_rel_gap`` and ``mip_abs_gap`` set explicitly, ``load_solution`` off, an optional
  MIP start, the incumbent, and the proven dual bound (``mip_dual_bound``). (The newer
  ``pyomo.contrib.solver`` ``highs`` interface solves the same models and reports the same bound,
  but takes no MIP start, which :func:`verify.encoding.extremes.network_extreme` uses.)
* :class:`HighsLP` -- one LP ``row_lower <= A x <= row_upper, col_lower <= x <= col_upper``
  loaded once into highspy and re-solved for many objectives and column bounds (warm-started
  from the last basis). This is what bound tightening uses. Measured on the layer-2 LP of a
  4-32-32-1 net (128 rows x 100 columns): about 1.1 ms per warm-started solve, against about
  2.3 ms for ``scipy.optimize.linprog(method='highs')``, which rebuilds the model every call.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import scipy.sparse as sp

from verify.numeric import tolerances as tol
from verify.errors import DimensionError, InputError

logger = logging.getLogger(__name__)

Status = Literal["optimal", "infeasible", "unbounded", "time_limit", "node_limit", "error"]
#: Every status a solve can end with. Only ``'optimal'`` means the value is proven (to the gap).
STATUSES: tuple[str, ...] = ("optimal", "infeasible", "unbounded", "time_limit", "node_limit", "error")


def _readonly(a: np.ndarray | None) -> np.ndarray | None:
    if a is None:
        return None
    a = np.array(a, dtype=float, copy=True)
    a.setflags(write=False)
    return a


def _check_limit(name: str, value: float | None) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (value > 0) or math.isnan(value):
        raise InputError(f"{name}: expected a positive number or None, found {value!r}")
    return float(value)


def _check_gap(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (value >= 0) or math.isinf(value):
        raise InputError(f"{name}: expected a finite number >= 0, found {value!r}")
    return float(value)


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
        object.__setattr__(self, "point", _readonly(self.point))

    @property
    def optimal(self) -> bool:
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

    time_limit = _check_limit("time_limit", time_limit)
    if node_limit is not None and (isinstance(node_limit, bool) or not isinstance(node_limit, int) or node_limit < 1):
        raise InputError(f"node_limit: expected a positive integer or None, found {node_limit!r}")
    if not isinstance(warmstart, bool):
        raise InputError(f"warmstart: expected True or False, found {warmstart!r}")
    mip_rel_gap = _check_gap("mip_rel_gap", mip_rel_gap)
    mip_abs_gap = _check_gap("mip_abs_gap", mip_abs_gap)
    feasibility_tol = _check_gap("feasibility_tol", feasibility_tol)
    mip_feasibility_tol = _check_gap("mip_feasibility_tol", mip_feasibility_tol)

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


# ------------------------------------------------------------------------------------------------
# Many small LPs through highspy
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class LPResult:
    """Outcome of one LP solve by :class:`HighsLP`.

    ``row_dual`` follows the HiGHS convention ``col_dual = c - A' row_dual`` for the minimisation
    of ``c'x`` (for ``sense='max'`` the duals are those of minimising ``-c'x``). Any ``row_dual``
    whatsoever gives a valid bound through :func:`verify.bounds.core.safe_lp_bound`; the optimal one gives
    the tight bound. ``farkas`` is HiGHS's dual ray of an infeasible LP (if any), to be checked
    before it is trusted (:func:`verify.bounds.core.safe_lp_bound` with a zero cost must come out > 0).
    """

    status: Status
    value: float | None
    x: np.ndarray | None
    row_dual: np.ndarray | None
    time: float
    sense: Literal["min", "max"] = "min"
    message: str = ""
    farkas: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "x", _readonly(self.x))
        object.__setattr__(self, "row_dual", _readonly(self.row_dual))
        object.__setattr__(self, "farkas", _readonly(self.farkas))


_HIGHS_SILENCED = False


def _new_highs() -> Any:
    """A silent ``highspy.Highs`` (the first construction prints a banner on the C stdout)."""
    global _HIGHS_SILENCED
    import highspy

    if not _HIGHS_SILENCED:
        from pyomo.common.tee import capture_output

        with capture_output(capture_fd=True):
            h = highspy.Highs()
        _HIGHS_SILENCED = True
    else:
        h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    return h


class HighsLP:
    """An LP ``min/max c'x`` s.t. ``row_lower <= A x <= row_upper``, ``col_lower <= x <= col_upper``,
    loaded once into highspy and solved for many cost vectors.

    Parameters
    ----------
    A
        ``m x n`` constraint matrix (dense or scipy sparse).
    row_lower, row_upper
        Row bounds (``-inf``/``inf`` allowed).
    col_lower, col_upper
        Column bounds.
    time_limit
        Seconds per solve, ``None`` for none.
    feasibility_tol
        Primal and dual feasibility tolerance.
    """

    def __init__(
        self,
        A: np.ndarray | sp.spmatrix | sp.sparray,
        row_lower: np.ndarray,
        row_upper: np.ndarray,
        col_lower: np.ndarray,
        col_upper: np.ndarray,
        *,
        time_limit: float | None = None,
        feasibility_tol: float = tol.LP_FEASIBILITY_TOL,
    ) -> None:
        import highspy

        self._hs = highspy
        A = sp.csc_matrix(A, dtype=float)
        m, n = A.shape
        rl, ru = np.asarray(row_lower, dtype=float), np.asarray(row_upper, dtype=float)
        cl, cu = np.asarray(col_lower, dtype=float), np.asarray(col_upper, dtype=float)
        for name, arr, size in (("row_lower", rl, m), ("row_upper", ru, m), ("col_lower", cl, n), ("col_upper", cu, n)):
            if arr.shape != (size,):
                raise DimensionError(f"{name}: expected shape {size}, found {'x'.join(map(str, arr.shape))}")
            if np.any(np.isnan(arr)):
                raise InputError(f"{name}: contains NaN")
        self.time_limit = _check_limit("time_limit", time_limit)
        self.feasibility_tol = _check_gap("feasibility_tol", feasibility_tol)
        self.shape = (m, n)
        inf = highspy.kHighsInf
        lp = highspy.HighsLp()
        lp.num_col_ = n
        lp.num_row_ = m
        lp.col_cost_ = np.zeros(n)
        lp.col_lower_ = np.where(np.isneginf(cl), -inf, cl)
        lp.col_upper_ = np.where(np.isposinf(cu), inf, cu)
        lp.row_lower_ = np.where(np.isneginf(rl), -inf, rl)
        lp.row_upper_ = np.where(np.isposinf(ru), inf, ru)
        lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lp.a_matrix_.start_ = A.indptr.astype(np.int32)
        lp.a_matrix_.index_ = A.indices.astype(np.int32)
        lp.a_matrix_.value_ = A.data.astype(float)
        h = _new_highs()
        h.setOptionValue("primal_feasibility_tolerance", self.feasibility_tol)
        h.setOptionValue("dual_feasibility_tolerance", self.feasibility_tol)
        if self.time_limit is not None:
            h.setOptionValue("time_limit", self.time_limit)
        st = h.passModel(lp)
        if st == highspy.HighsStatus.kError:
            raise InputError("A: HiGHS rejected the LP data")
        self._h = h
        self._idx = np.arange(n, dtype=np.int32)
        self._col_lower = self._cur_lower = cl.copy()
        self._col_upper = self._cur_upper = cu.copy()

    def solve(
        self,
        cost: np.ndarray,
        *,
        sense: Literal["min", "max"] = "min",
        col_lower: np.ndarray | None = None,
        col_upper: np.ndarray | None = None,
    ) -> LPResult:
        """Solve for one cost vector; warm-started from the previous basis.

        ``col_lower``/``col_upper`` replace the column bounds for this solve (the original ones
        are restored on the next solve that does not give them). On an infeasible LP,
        ``farkas`` holds HiGHS's dual ray if it has one.
        """
        hs = self._hs
        n = self.shape[1]
        c = np.asarray(cost, dtype=float)
        if c.shape != (n,):
            raise DimensionError(f"cost: expected shape {n}, found {'x'.join(map(str, c.shape))}")
        if sense not in ("min", "max"):
            raise InputError(f"sense: expected 'min' or 'max', found {sense!r}")
        h = self._h
        cl = self._col_lower if col_lower is None else np.asarray(col_lower, dtype=float)
        cu = self._col_upper if col_upper is None else np.asarray(col_upper, dtype=float)
        if cl.shape != (n,) or cu.shape != (n,):
            raise DimensionError(f"col_lower: expected shape {n}")
        if cl is not self._cur_lower or cu is not self._cur_upper:
            if not (np.array_equal(cl, self._cur_lower) and np.array_equal(cu, self._cur_upper)):
                inf = hs.kHighsInf
                h.changeColsBounds(n, self._idx, np.where(np.isneginf(cl), -inf, cl), np.where(np.isposinf(cu), inf, cu))
            self._cur_lower, self._cur_upper = cl, cu
        # always minimise: for 'max', minimise -c (the duals then belong to -c)
        h.changeColsCost(n, self._idx, -c if sense == "max" else c)
        t0 = time.perf_counter()
        h.run()
        ms = h.getModelStatus()
        M = hs.HighsModelStatus
        if ms not in (M.kOptimal, M.kInfeasible, M.kUnbounded, M.kTimeLimit):
            # a failed warm start is retried once from scratch before giving up
            h.clearSolver()
            h.run()
            ms = h.getModelStatus()
        elapsed = time.perf_counter() - t0
        status: Status
        if ms == M.kOptimal:
            status = "optimal"
        elif ms == M.kInfeasible:
            status = "infeasible"
        elif ms == M.kUnbounded:
            status = "unbounded"
        elif ms == M.kTimeLimit:
            status = "time_limit"
        elif ms == M.kIterationLimit:
            status = "node_limit"
        else:
            status = "error"
        msg = h.modelStatusToString(ms)
        if status != "optimal":
            farkas = None
            if status == "infeasible":
                _, has_ray, ray = h.getDualRay()
                if has_ray:
                    farkas = np.array(ray, dtype=float)
            logger.debug("LP not optimal: %s", msg)
            return LPResult(status, None, None, None, elapsed, sense, msg, farkas)
        sol = h.getSolution()
        x = np.array(sol.col_value, dtype=float)
        y = np.array(sol.row_dual, dtype=float) if sol.dual_valid else None
        val = float(h.getInfo().objective_function_value)
        return LPResult(status, -val if sense == "max" else val, x, y, elapsed, sense, msg)
