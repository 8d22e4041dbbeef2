"""Linear programs with HiGHS through highspy, read by status (never by exception).

One result type, :class:`LPResult`, for both entry points:

* :class:`HighsLP` -- one LP ``row_lower <= A x <= row_upper, col_lower <= x <= col_upper``
  loaded once and re-solved for many objectives and column bounds (warm-started from the last
  basis), with row duals and Farkas rays. This is what bound tightening uses. Measured on the
  layer-2 LP of a 4-32-32-1 net (128 rows x 100 columns): about 1.1 ms per warm-started solve,
  against about 2.3 ms for ``scipy.optimize.linprog(method='highs')``, which rebuilds the model
  every call.
* :func:`solve_lp` -- one small dense LP (a few dozen rows) for the geometry of
  :mod:`verify.regions`: Chebyshev balls (:func:`chebyshev_ball`: full-dimensionality tests,
  interior points) and row-tightening LPs (redundancy). The cost is dominated by the call
  overhead (about 0.2 ms with highspy directly against about 1.2 ms through ``linprog``), so one
  solver object per thread is reused and the model is passed as dense row-wise arrays.

Instances come from :func:`verify.solvers.factory.new_highs`; statuses from
:data:`verify.solvers.factory.MODEL_STATUS`.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import highspy
import numpy as np
import scipy.sparse as sp

from verify.errors import DimensionError, InputError, SolverError
from verify.numeric import tolerances
from verify.numeric.arrays import readonly_or_none
from verify.solvers.factory import INF, model_status, new_highs
from verify.solvers.options import check_limit, check_nonneg

logger = logging.getLogger(__name__)

__all__ = ["Ball", "HighsLP", "LPResult", "chebyshev_ball", "solve_lp"]

_local = threading.local()


@dataclass(frozen=True, eq=False)
class LPResult:
    """Outcome of one LP solve, as plain data (no solver object).

    Attributes
    ----------
    status
        A name of :func:`verify.solvers.factory.model_status`: ``'optimal'``, ``'infeasible'``,
        ``'unbounded'``, ``'unbounded_or_infeasible'``, ``'time_limit'``, ``'iteration_limit'``
        or ``'error'``. Only ``'optimal'`` carries ``value`` and ``x``.
    value
        The objective value ``c'x`` at ``x`` (``None`` unless optimal).
    x
        The optimal point (``None`` unless optimal).
    row_dual
        HiGHS row duals, convention ``col_dual = c - A' row_dual`` for the minimisation of
        ``c'x`` (for ``sense='max'`` the duals are those of minimising ``-c'x``). Any
        ``row_dual`` whatsoever gives a valid bound through :func:`verify.bounds.lp.safe_lp_bound`;
        the optimal one gives the tight bound. ``None`` when not available.
    time
        Wall-clock seconds of the solve.
    sense
        ``'min'`` or ``'max'``.
    message
        HiGHS's model status, verbatim.
    farkas
        HiGHS's dual ray of an infeasible LP (if any), to be checked before it is trusted
        (:func:`verify.bounds.lp.safe_lp_bound` with a zero cost must come out > 0).
    """

    status: str
    value: float | None = None
    x: np.ndarray | None = None
    row_dual: np.ndarray | None = None
    time: float = 0.0
    sense: Literal["min", "max"] = "min"
    message: str = ""
    farkas: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "x", readonly_or_none(self.x))
        object.__setattr__(self, "row_dual", readonly_or_none(self.row_dual))
        object.__setattr__(self, "farkas", readonly_or_none(self.farkas))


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
        feasibility_tol: float = tolerances.LP_FEASIBILITY_TOL,
    ) -> None:
        A = sp.csc_matrix(A, dtype=float)
        m, n = A.shape
        rl, ru = np.asarray(row_lower, dtype=float), np.asarray(row_upper, dtype=float)
        cl, cu = np.asarray(col_lower, dtype=float), np.asarray(col_upper, dtype=float)
        for name, arr, size in (("row_lower", rl, m), ("row_upper", ru, m), ("col_lower", cl, n), ("col_upper", cu, n)):
            if arr.shape != (size,):
                raise DimensionError(f"{name}: expected shape {size}, found {'x'.join(map(str, arr.shape))}")
            if np.any(np.isnan(arr)):
                raise InputError(f"{name}: contains NaN")
        self.time_limit = check_limit("time_limit", time_limit)
        self.feasibility_tol = check_nonneg("feasibility_tol", feasibility_tol)
        self.shape = (m, n)
        inf = INF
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
        h = new_highs()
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

        Parameters
        ----------
        cost
            The objective ``c`` (length ``n``).
        sense
            ``'min'`` or ``'max'`` (HiGHS always minimises: ``-c`` for ``'max'``, whose duals are
            then reported).
        col_lower, col_upper
            Column bounds for this solve only (the original ones are restored on the next solve
            that does not give them).

        Returns
        -------
        LPResult
            On an infeasible LP, ``farkas`` holds HiGHS's dual ray if it has one.

        Raises
        ------
        DimensionError
            ``cost`` or the column bounds have the wrong length.
        InputError
            ``sense`` is not ``'min'`` or ``'max'``.
        """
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
                h.changeColsBounds(n, self._idx, np.where(np.isneginf(cl), -INF, cl), np.where(np.isposinf(cu), INF, cu))
            self._cur_lower, self._cur_upper = cl, cu
        # always minimise: for 'max', minimise -c (the duals then belong to -c)
        h.changeColsCost(n, self._idx, -c if sense == "max" else c)
        t0 = time.perf_counter()
        h.run()
        ms = h.getModelStatus()
        M = highspy.HighsModelStatus
        if ms not in (M.kOptimal, M.kInfeasible, M.kUnbounded, M.kTimeLimit):
            # a failed warm start is retried once from scratch before giving up
            h.clearSolver()
            h.run()
            ms = h.getModelStatus()
        elapsed = time.perf_counter() - t0
        status = model_status(ms)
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


def _solver(feas_tol: float) -> highspy.Highs:
    """This thread's reused HiGHS instance, with the feasibility tolerances set."""
    h = getattr(_local, "highs", None)
    if h is None:
        h = new_highs()
        _local.highs = h
    h.setOptionValue("primal_feasibility_tolerance", feas_tol)
    h.setOptionValue("dual_feasibility_tolerance", feas_tol)
    return h


def solve_lp(
    c: np.ndarray,
    A: np.ndarray,
    row_lower: np.ndarray,
    row_upper: np.ndarray,
    col_lower: np.ndarray,
    col_upper: np.ndarray,
    *,
    feas_tol: float = tolerances.LP_FEASIBILITY_TOL,
) -> LPResult:
    """Minimise ``c @ x`` subject to ``row_lower <= A x <= row_upper``, ``col_lower <= x <= col_upper``.

    Parameters
    ----------
    c
        The cost vector (length ``n``).
    A
        Dense constraint matrix (``m x n``).
    row_lower, row_upper, col_lower, col_upper
        Bounds; infinite ones are given as ``+-np.inf``.
    feas_tol
        Primal and dual feasibility tolerance.

    Returns
    -------
    LPResult
        ``x`` and ``value`` only when optimal; ``row_dual`` is not reported.
    """
    A = np.asarray(A, dtype=float)
    m, n = A.shape
    lp = highspy.HighsLp()
    lp.num_col_ = n
    lp.num_row_ = m
    lp.col_cost_ = np.asarray(c, dtype=float)
    lp.col_lower_ = np.where(np.isfinite(col_lower), col_lower, -INF).astype(float)
    lp.col_upper_ = np.where(np.isfinite(col_upper), col_upper, INF).astype(float)
    lp.row_lower_ = np.where(np.isfinite(row_lower), row_lower, -INF).astype(float)
    lp.row_upper_ = np.where(np.isfinite(row_upper), row_upper, INF).astype(float)
    lp.a_matrix_.format_ = highspy.MatrixFormat.kRowwise
    lp.a_matrix_.start_ = np.arange(0, n * m + 1, n, dtype=np.int32) if m else np.zeros(1, np.int32)
    lp.a_matrix_.index_ = np.tile(np.arange(n, dtype=np.int32), m)
    lp.a_matrix_.value_ = A.ravel()
    h = _solver(feas_tol)
    h.clearModel()
    h.passModel(lp)
    t0 = time.perf_counter()
    run_status = h.run()
    elapsed = time.perf_counter() - t0
    st = h.getModelStatus()
    msg = h.modelStatusToString(st)
    if run_status == highspy.HighsStatus.kError:
        logger.debug("HiGHS run returned an error (model status %s)", msg)
    name = model_status(st)
    if name != "optimal":
        if name not in ("infeasible", "unbounded", "unbounded_or_infeasible"):
            logger.debug("LP ended with HiGHS status %s", msg)
        return LPResult(name, time=elapsed, message=msg)
    x = np.asarray(h.getSolution().col_value, dtype=np.float64)
    return LPResult("optimal", float(c @ x), x, time=elapsed, message=msg)


@dataclass(frozen=True)
class Ball:
    """A Chebyshev ball.

    Attributes
    ----------
    status
        ``'optimal'`` or ``'infeasible'`` (the set is empty).
    center
        The centre (``None`` when empty).
    radius
        ``-inf`` when the set is empty, else at most the cap given to :func:`chebyshev_ball`.
    """

    status: str
    center: np.ndarray | None
    radius: float


def chebyshev_ball(
    A: np.ndarray,
    b: np.ndarray,
    *,
    Aeq: np.ndarray | None = None,
    beq: np.ndarray | Sequence[float] | None = None,
    cap: float = tolerances.REGION_RADIUS_CAP,
    feas_tol: float = tolerances.LP_FEASIBILITY_TOL,
) -> Ball:
    r"""Largest ball inside ``{x : A x <= b}`` (within the affine set ``Aeq x = beq`` if given).

    .. math:: \max_{x, r} r \quad \text{s.t.}\ a_i^\top x + r \|P a_i\| \le b_i,\ 0 \le r \le \text{cap},
              \ A_{eq} x = b_{eq},

    where ``P`` projects onto the null space of ``Aeq`` (so the ball lives in the affine set).
    The cap keeps the LP bounded for unbounded polyhedra; it only has to exceed the radius
    threshold it is compared with.

    Parameters
    ----------
    A, b
        The polyhedron ``A x <= b``.
    Aeq, beq
        An optional affine set ``Aeq x = beq``.
    cap
        Upper bound of the radius.
    feas_tol
        LP feasibility tolerance.

    Returns
    -------
    Ball

    Raises
    ------
    SolverError
        HiGHS ended with a status other than optimal or infeasible (never read as "empty").
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    b = np.asarray(b, dtype=float).ravel()
    n = A.shape[1]
    if Aeq is not None and len(Aeq):
        Aeq = np.atleast_2d(np.asarray(Aeq, dtype=float))
        beq = np.asarray(beq, dtype=float).ravel()
        Q, _ = np.linalg.qr(Aeq.T)
        Ap = A - (A @ Q) @ Q.T
    else:
        Aeq = np.zeros((0, n))
        beq = np.zeros(0)
        Ap = A
    norms = np.linalg.norm(Ap, axis=1)
    M = np.zeros((len(A) + len(Aeq), n + 1))
    M[: len(A), :n] = A
    M[: len(A), n] = norms
    M[len(A) :, :n] = Aeq
    lo = np.concatenate([np.full(len(A), -np.inf), beq])
    hi = np.concatenate([b, beq])
    c = np.zeros(n + 1)
    c[n] = -1.0
    res = solve_lp(
        c, M, lo, hi, np.r_[np.full(n, -np.inf), 0.0], np.r_[np.full(n, np.inf), cap], feas_tol=feas_tol
    )
    if res.status == "infeasible":
        return Ball("infeasible", None, -np.inf)
    if res.status != "optimal" or res.x is None:
        raise SolverError(f"Chebyshev-ball LP ({len(A)} rows, {n} columns) ended with status {res.status} ({res.message})")
    return Ball("optimal", res.x[:n], float(res.x[n]))
