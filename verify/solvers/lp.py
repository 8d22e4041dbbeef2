"""Small dense LPs with HiGHS through highspy, read by status (never by exception).

Only the geometry of :mod:`verify.regions` uses this: Chebyshev balls (full-dimensionality
tests, interior points) and row-tightening LPs (redundancy). Each LP is a few dozen rows; the
cost is dominated by the call overhead (about 0.2 ms with highspy directly against about 1.2 ms
through ``scipy.optimize.linprog``), so one solver object per thread is reused and the model is
passed as dense row-wise arrays.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Sequence
from dataclasses import dataclass

import highspy
import numpy as np

from verify.numeric import tolerances
from verify.errors import SolverError

logger = logging.getLogger(__name__)

# The pybind class: the Python wrapper ``highspy.Highs`` prints a banner on stdout the first time
# it is constructed, and a library must not print.
_HighsClass = getattr(highspy, "_Highs", highspy.Highs)
_INF = highspy.kHighsInf
_local = threading.local()

_STATUS = {
    highspy.HighsModelStatus.kOptimal: "optimal",
    highspy.HighsModelStatus.kInfeasible: "infeasible",
    highspy.HighsModelStatus.kUnbounded: "unbounded",
    highspy.HighsModelStatus.kUnboundedOrInfeasible: "unbounded_or_infeasible",
}


@dataclass(frozen=True)
class LpResult:
    """Outcome of one LP: ``status`` is ``"optimal"``, ``"infeasible"``, ``"unbounded"``,
    ``"unbounded_or_infeasible"`` or ``"error:<HiGHS status>"``; ``x`` and ``value`` are set only
    when optimal."""

    status: str
    x: np.ndarray | None = None
    value: float | None = None


def _solver(feas_tol: float) -> object:
    h = getattr(_local, "highs", None)
    if h is None:
        h = _HighsClass()
        h.setOptionValue("output_flag", False)
        # no "threads" option: HiGHS keeps one global scheduler per process, and a run whose
        # thread count differs from the one it was started with fails ("Not Set" status)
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
) -> LpResult:
    """Minimise ``c @ x`` subject to ``row_lower <= A x <= row_upper``, ``col_lower <= x <= col_upper``.

    Infinite bounds are given as ``+-np.inf``. ``A`` is dense (rows x cols).
    """
    A = np.asarray(A, dtype=float)
    m, n = A.shape
    lp = highspy.HighsLp()
    lp.num_col_ = n
    lp.num_row_ = m
    lp.col_cost_ = np.asarray(c, dtype=float)
    lp.col_lower_ = np.where(np.isfinite(col_lower), col_lower, -_INF).astype(float)
    lp.col_upper_ = np.where(np.isfinite(col_upper), col_upper, _INF).astype(float)
    lp.row_lower_ = np.where(np.isfinite(row_lower), row_lower, -_INF).astype(float)
    lp.row_upper_ = np.where(np.isfinite(row_upper), row_upper, _INF).astype(float)
    lp.a_matrix_.format_ = highspy.MatrixFormat.kRowwise
    lp.a_matrix_.start_ = np.arange(0, n * m + 1, n, dtype=np.int32) if m else np.zeros(1, np.int32)
    lp.a_matrix_.index_ = np.tile(np.arange(n, dtype=np.int32), m)
    lp.a_matrix_.value_ = A.ravel()
    h = _solver(feas_tol)
    h.clearModel()  # type: ignore[attr-defined]
    h.passModel(lp)  # type: ignore[attr-defined]
    run_status = h.run()  # type: ignore[attr-defined]
    st = h.getModelStatus()  # type: ignore[attr-defined]
    if run_status == highspy.HighsStatus.kError:
        logger.debug("HiGHS run returned an error (model status %s)", h.modelStatusToString(st))  # type: ignore[attr-defined]
    name = _STATUS.get(st)
    if name is None:
        name = "error:" + h.modelStatusToString(st)  # type: ignore[attr-defined]
        logger.debug("LP ended with HiGHS status %s", name)
        return LpResult(name)
    if name != "optimal":
        return LpResult(name)
    x = np.asarray(h.getSolution().col_value, dtype=np.float64)  # type: ignore[attr-defined]
    return LpResult("optimal", x, float(c @ x))


@dataclass(frozen=True)
class Ball:
    """A Chebyshev ball: ``status`` as in :class:`LpResult`; ``radius`` is ``-inf`` when the set is
    empty and at most the cap given to :func:`chebyshev_ball`."""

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
        raise SolverError(f"Chebyshev-ball LP ({len(A)} rows, {n} columns) ended with status {res.status}")
    return Ball("optimal", res.x[:n], float(res.x[n]))
