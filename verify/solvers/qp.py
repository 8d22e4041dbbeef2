"""Convex QPs and LPs with highspy directly (about 7x faster than through Pyomo for many small
problems, STACK_NOTES.md). HiGHS minimises ``(1/2) x'Qx + c'x``: pass ``Q = 2P`` for ``x'Px``.

Only :mod:`verify.solvers` imports highspy; callers get plain :class:`QPResult` values. Instances
come from :func:`verify.solvers.factory.new_highs`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import highspy
import numpy as np
from numpy.typing import ArrayLike

from verify.numeric.tolerances import LP_FEASIBILITY_TOL
from verify.solvers.factory import INF, model_status, new_highs

__all__ = ["QP_ITERATION_LIMIT", "QPModel", "QPResult", "solve_qp"]

#: Iteration cap of HiGHS's QP solver per solve (the small QPs here need at most a few hundred).
QP_ITERATION_LIMIT = 2000


@dataclass(frozen=True)
class QPResult:
    """Outcome of one QP (or LP) solve by :class:`QPModel`, as plain data.

    Attributes
    ----------
    status
        A name of :func:`verify.solvers.factory.model_status`: optimal, infeasible, unbounded,
        unbounded_or_infeasible, time_limit, iteration_limit, error.
    value
        The objective ``(1/2) x'Qx + c'x`` (NaN unless optimal).
    x
        The optimal point (``None`` unless optimal).
    row_dual
        HiGHS row duals (d objective / d row bound): negative on an active upper bound.
    """

    status: str
    value: float
    x: np.ndarray | None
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
        row_lower: ArrayLike,
        row_upper: ArrayLike,
        col_lower: ArrayLike,
        col_upper: ArrayLike,
        *,
        Q: np.ndarray | None = None,
        c: ArrayLike | None = None,
        feasibility_tol: float = LP_FEASIBILITY_TOL,
        time_limit: float | None = None,
    ) -> None:
        A = np.atleast_2d(np.asarray(A, dtype=float))
        m, N = A.shape if A.size else (0, len(col_lower))
        self.n_cols = N
        self._A = A if m else np.zeros((0, N))
        # The objective is scaled to unit size inside the solver (HiGHS's optimality tolerances
        # are absolute: a P of order 1e-6 otherwise costs digits in the duals); values and duals
        # are scaled back, so callers never see it.
        Qa = None if Q is None else np.asarray(Q, dtype=float)
        ca = np.zeros(N) if c is None else np.asarray(c, dtype=float)
        mag = float(np.max(np.abs(Qa))) if Qa is not None and Qa.size else float(np.max(np.abs(ca), initial=0.0))
        self._scale = mag if mag > 0 and math.isfinite(mag) else 1.0
        self._Q = None if Qa is None else Qa / self._scale
        self._c = ca / self._scale
        Q = self._Q
        c = self._c
        self.fallbacks = 0
        h = new_highs()
        h.setOptionValue("primal_feasibility_tolerance", feasibility_tol)
        h.setOptionValue("dual_feasibility_tolerance", feasibility_tol)
        # HiGHS's active-set QP solver can cycle on degenerate relaxations; a generous
        # iteration limit turns a hang into a reported "iteration_limit" status.
        h.setOptionValue("qp_iteration_limit", QP_ITERATION_LIMIT)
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

    def set_col_bounds(self, cols: ArrayLike, lower: ArrayLike, upper: ArrayLike) -> None:
        """Replace the bounds of the columns ``cols`` (kept for later solves).

        Parameters
        ----------
        cols
            Column indices.
        lower, upper
            Their new bounds.
        """
        cols = np.asarray(cols, dtype=np.int32)
        if cols.size:
            self._h.changeColsBounds(cols.size, cols, np.asarray(lower, dtype=float), np.asarray(upper, dtype=float))

    def _solve_clarabel(self) -> QPResult:
        """Fallback when HiGHS's QP solver fails: the interior-point solver Clarabel on the same
        problem (current bounds), at tight tolerances. Its optimum is a floating-point answer
        like HiGHS's; the certificate's proof never rests on it."""
        import clarabel
        import scipy.sparse as sp

        self.fallbacks += 1
        lp = self._h.getLp()
        N = self.n_cols
        cl, cu = np.asarray(lp.col_lower_, dtype=float), np.asarray(lp.col_upper_, dtype=float)
        rl, ru = np.asarray(lp.row_lower_, dtype=float), np.asarray(lp.row_upper_, dtype=float)
        eq_rows, eq_rhs, in_rows, in_rhs, tags = [], [], [], [], []
        I = np.eye(N)
        for i in range(len(rl)):
            a = self._A[i]
            if rl[i] == ru[i]:
                eq_rows.append(a)
                eq_rhs.append(ru[i])
                tags.append(("eq", i))
                continue
            if ru[i] < INF:
                in_rows.append(a)
                in_rhs.append(ru[i])
                tags.append(("up", i))
            if rl[i] > -INF:
                in_rows.append(-a)
                in_rhs.append(-rl[i])
                tags.append(("lo", i))
        for j in range(N):
            if cl[j] == cu[j]:
                eq_rows.append(I[j])
                eq_rhs.append(cu[j])
                continue
            if cu[j] < INF:
                in_rows.append(I[j])
                in_rhs.append(cu[j])
            if cl[j] > -INF:
                in_rows.append(-I[j])
                in_rhs.append(-cl[j])
        Acon = np.vstack([np.array(eq_rows).reshape(-1, N), np.array(in_rows).reshape(-1, N)])
        b = np.concatenate([np.array(eq_rhs, dtype=float), np.array(in_rhs, dtype=float)])
        Pm = np.zeros((N, N))
        if self._Q is not None:
            k = self._Q.shape[0]
            Pm[:k, :k] = self._Q
        cones = []
        if eq_rows:
            cones.append(clarabel.ZeroConeT(len(eq_rows)))
        if in_rows:
            cones.append(clarabel.NonnegativeConeT(len(in_rows)))
        st = clarabel.DefaultSettings()
        st.verbose = False
        st.tol_gap_abs = st.tol_gap_rel = 1e-12
        st.tol_feas = 1e-12
        st.max_iter = 400
        sol = clarabel.DefaultSolver(sp.csc_matrix(np.triu(Pm)), self._c, sp.csc_matrix(Acon), b, cones, st).solve()
        name = str(sol.status)
        if "PrimalInfeasible" in name:
            return QPResult("infeasible", float("nan"), None)
        if not name.endswith("Solved") or "Almost" in name:
            return QPResult("error", float("nan"), None)
        x = np.asarray(sol.x, dtype=float)
        z = np.asarray(sol.z, dtype=float)
        duals = np.zeros(len(rl))
        n_eq = len(eq_rows)
        k_in = 0
        k_eq = 0
        for tag, i in tags:  # HiGHS convention: d objective / d row bound
            if tag == "eq":
                duals[i] = -z[k_eq]
                k_eq += 1
            elif tag == "up":
                duals[i] -= z[n_eq + k_in]
                k_in += 1
            else:
                duals[i] += z[n_eq + k_in]
                k_in += 1
        value = float(0.5 * x @ Pm @ x + self._c @ x)
        return QPResult("optimal", value * self._scale, x, duals * self._scale)

    def set_cost(self, c: ArrayLike) -> None:
        """Replace the linear cost ``c`` (scaled like the objective).

        Parameters
        ----------
        c
            The new cost vector (length ``n_cols``).
        """
        c = np.asarray(c, dtype=float) / self._scale
        self._c = c
        self._h.changeColsCost(c.size, np.arange(c.size, dtype=np.int32), c)

    def solve(self) -> QPResult:
        """Solve with the current bounds and cost.

        A failed or cycling HiGHS solve is retried on fresh copies of the model (with and
        without presolve), then by Clarabel (counted in ``fallbacks``).

        Returns
        -------
        QPResult
        """
        h = self._h
        h.run()
        status = model_status(h.getModelStatus())
        if status in ("error", "iteration_limit"):
            # HiGHS's QP solver occasionally fails (kSolveError) or cycles on a model modified in
            # place, while a fresh instance of the same model solves it: retry on fresh copies
            # (the second without presolve) and keep the one that worked.
            for presolve in ("on", "off"):
                fresh = new_highs()
                for name in ("output_flag", "primal_feasibility_tolerance", "dual_feasibility_tolerance",
                             "time_limit", "qp_iteration_limit"):
                    fresh.setOptionValue(name, h.getOptionValue(name)[1])
                fresh.setOptionValue("presolve", presolve)
                fresh.passModel(h.getModel())
                fresh.run()
                status = model_status(fresh.getModelStatus())
                if status not in ("error", "iteration_limit"):
                    self._h = h = fresh
                    break
            else:
                return self._solve_clarabel()
        if status != "optimal":
            return QPResult(status, float("nan"), None)
        sol = h.getSolution()
        x = np.array(sol.col_value, dtype=float)
        duals = np.array(sol.row_dual, dtype=float) * self._scale if sol.dual_valid else None
        return QPResult(status, float(h.getInfo().objective_function_value) * self._scale, x, duals)


def solve_qp(
    A: np.ndarray,
    row_lower: ArrayLike,
    row_upper: ArrayLike,
    *,
    Q: np.ndarray | None,
    c: ArrayLike | None = None,
    col_lower: ArrayLike | None = None,
    col_upper: ArrayLike | None = None,
    n: int | None = None,
) -> QPResult:
    """One-shot solve of a QP (or LP with ``Q=None``) with free columns by default.

    Parameters
    ----------
    A, row_lower, row_upper
        Rows ``row_lower <= A x <= row_upper`` (``A`` may have no rows: then give ``n``).
    Q
        Hessian of the leading block (``None`` for an LP); HiGHS minimises ``(1/2) x'Qx + c'x``.
    c
        Linear cost (default 0).
    col_lower, col_upper
        Column bounds (default free).
    n
        Number of columns when ``A`` has no rows.

    Returns
    -------
    QPResult
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    N = A.shape[1] if A.size else int(n or 0)
    cl = np.full(N, -np.inf) if col_lower is None else col_lower
    cu = np.full(N, np.inf) if col_upper is None else col_upper
    return QPModel(A, row_lower, row_upper, cl, cu, Q=Q, c=c).solve()
