"""Convex QPs and LPs with highspy directly (about 7x faster than through Pyomo for many small
problems, STACK_NOTES.md). HiGHS minimises ``(1/2) x'Qx + c'x``: pass ``Q = 2P`` for ``x'Px``.

Only this subpackage imports highspy; callers get plain :class:`QPResult` values.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..tolerances import LP_FEASIBILITY_TOL

try:  # highspy is a core dependency; the import is here so the error names it
    import highspy
except ImportError as exc:  # pragma: no cover
    raise ImportError("highspy is required: pip install highspy") from exc

INF = highspy.kHighsInf


def _swallow_banner() -> None:
    """HiGHS prints a copyright banner on stdout when the first ``Highs`` object of a process is
    created, before any option can be set. That would corrupt ``--json`` output, so the first
    instance is created here with file descriptor 1 pointed at /dev/null."""
    import os
    import sys

    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError):  # no real stdout (embedded use): nothing to protect
        highspy.Highs()
        return
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        highspy.Highs()
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(null)


_swallow_banner()

_STATUS = {
    highspy.HighsModelStatus.kOptimal: "optimal",
    highspy.HighsModelStatus.kInfeasible: "infeasible",
    highspy.HighsModelStatus.kUnbounded: "unbounded",
    highspy.HighsModelStatus.kUnboundedOrInfeasible: "unbounded_or_infeasible",
    highspy.HighsModelStatus.kTimeLimit: "time_limit",
    highspy.HighsModelStatus.kIterationLimit: "iteration_limit",
}


@dataclass(frozen=True)
class QPResult:
    """Outcome of one solve. ``status`` is one of optimal, infeasible, unbounded,
    unbounded_or_infeasible, time_limit, iteration_limit, error."""

    status: str
    value: float
    x: np.ndarray | None
    #: HiGHS row duals (d objective / d row bound): negative on an active upper bound.
    row_dual: np.ndarray | None = None


class QPModel:
    """A persistent HiGHS model ``min (1/2) x'Qx + c'x  s.t.  rl <= A x <= ru, cl <= x <= cu``
    whose column bounds can be changed between solves (branch and bound).

    Parameters
    ----------
    A
        Dense constraint matrix (m x N); rows may be empty (m = 0).
    Q
        Dense symmetric Hessian of the leading ``k x k`` block of the variables (others have none),
        or ``None`` for an LP.
    """

    def __init__(
        self,
        A: np.ndarray,
        row_lower: Sequence[float],
        row_upper: Sequence[float],
        col_lower: Sequence[float],
        col_upper: Sequence[float],
        *,
        Q: np.ndarray | None = None,
        c: Sequence[float] | None = None,
        feasibility_tol: float = LP_FEASIBILITY_TOL,
        time_limit: float | None = None,
    ) -> None:
        A = np.atleast_2d(np.asarray(A, dtype=float))
        m, N = A.shape if A.size else (0, len(col_lower))
        self.n_cols = N
        h = highspy.Highs()
        h.setOptionValue("output_flag", False)
        h.setOptionValue("primal_feasibility_tolerance", feasibility_tol)
        h.setOptionValue("dual_feasibility_tolerance", feasibility_tol)
        if time_limit is not None:
            h.setOptionValue("time_limit", float(time_limit))
        lp = highspy.HighsLp()
        lp.num_col_ = N
        lp.num_row_ = m
        lp.col_cost_ = np.zeros(N) if c is None else np.asarray(c, dtype=float)
        lp.col_lower_ = np.where(np.isfinite(col_lower), col_lower, -INF).astype(float)
        lp.col_upper_ = np.where(np.isfinite(col_upper), col_upper, INF).astype(float)
        lp.row_lower_ = np.where(np.isfinite(row_lower), row_lower, -INF).astype(float) if m else np.zeros(0)
        lp.row_upper_ = np.where(np.isfinite(row_upper), row_upper, INF).astype(float) if m else np.zeros(0)
        lp.a_matrix_.format_ = highspy.MatrixFormat.kRowwise
        if m:
            rows, cols = np.nonzero(A)
            start = np.searchsorted(rows, np.arange(m + 1))
            lp.a_matrix_.start_ = start.astype(np.int32)
            lp.a_matrix_.index_ = cols.astype(np.int32)
            lp.a_matrix_.value_ = A[rows, cols]
        else:
            lp.a_matrix_.start_ = np.zeros(1, dtype=np.int32)
            lp.a_matrix_.index_ = np.zeros(0, dtype=np.int32)
            lp.a_matrix_.value_ = np.zeros(0)
        h.passModel(lp)
        if Q is not None:
            Q = np.asarray(Q, dtype=float)
            k = Q.shape[0]
            start_h, idx, val = [], [], []
            for j in range(N):
                start_h.append(len(idx))
                if j < k:
                    for i in range(j, k):
                        if Q[i, j] != 0.0:
                            idx.append(i)
                            val.append(Q[i, j])
            start_h.append(len(idx))
            h.passHessian(
                N, len(idx), highspy.HessianFormat.kTriangular,
                np.array(start_h, dtype=np.int32), np.array(idx, dtype=np.int32), np.array(val, dtype=float),
            )
        self._h = h

    def set_col_bounds(self, cols: Sequence[int], lower: Sequence[float], upper: Sequence[float]) -> None:
        cols = np.asarray(cols, dtype=np.int32)
        if cols.size:
            self._h.changeColsBounds(cols.size, cols, np.asarray(lower, dtype=float), np.asarray(upper, dtype=float))

    def set_cost(self, c: Sequence[float]) -> None:
        c = np.asarray(c, dtype=float)
        self._h.changeColsCost(c.size, np.arange(c.size, dtype=np.int32), c)

    def solve(self) -> QPResult:
        h = self._h
        h.run()
        status = _STATUS.get(h.getModelStatus(), "error")
        if status != "optimal":
            return QPResult(status, float("nan"), None)
        sol = h.getSolution()
        x = np.array(sol.col_value, dtype=float)
        duals = np.array(sol.row_dual, dtype=float) if sol.dual_valid else None
        return QPResult(status, float(h.getInfo().objective_function_value), x, duals)


def solve_qp(
    A: np.ndarray,
    row_lower: Sequence[float],
    row_upper: Sequence[float],
    *,
    Q: np.ndarray | None,
    c: Sequence[float] | None = None,
    col_lower: Sequence[float] | None = None,
    col_upper: Sequence[float] | None = None,
    n: int | None = None,
) -> QPResult:
    """One-shot solve of a QP (or LP with ``Q=None``) with free columns by default."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    N = A.shape[1] if A.size else int(n or 0)
    cl = np.full(N, -np.inf) if col_lower is None else col_lower
    cu = np.full(N, np.inf) if col_upper is None else col_upper
    return QPModel(A, row_lower, row_upper, cl, cu, Q=Q, c=c).solve()
