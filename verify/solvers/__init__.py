"""The one door to the numerical solvers: HiGHS (through highspy and Pyomo), SCIP and Clarabel.

From a model (Pyomo, or LP/QP data as arrays) to a plain frozen result: status, value, point,
bound, duals; the rest of the toolkit never sees a solver object. Statuses are read from
termination conditions (an infeasible problem is an outcome, never an exception), gaps are set
to 0.

* :mod:`.factory` -- the one way to build a silent HiGHS instance (:func:`new_highs`) and the
  one map of HiGHS model statuses (:func:`model_status`);
* :mod:`.lp` -- LPs with highspy: :class:`HighsLP` (one LP, many objectives, duals and Farkas
  rays) and :func:`solve_lp` / :func:`chebyshev_ball` for small dense LPs, one result type
  :class:`LPResult`;
* :mod:`.qp` -- convex QPs with highspy and the Clarabel fallback (:class:`QPModel`, :class:`QPResult`);
* :mod:`.highs` -- Pyomo models (MILP/LP) through ``appsi_highs`` (:func:`solve_model`,
  :class:`SolveResult`);
* :mod:`.scip` -- Pyomo models with quadratic constraints through SCIP (optional pyscipopt);
* :mod:`.options` -- validation of limits and tolerances.

Only this package imports highspy, pyscipopt and clarabel; Pyomo is imported here (lazily, when
a model is solved) and by the formulation module :mod:`verify.encoding.bigm`.
"""

from verify.solvers.factory import model_status, new_highs
from verify.solvers.highs import SolveResult, solve_model
from verify.solvers.lp import Ball, HighsLP, LPResult, chebyshev_ball, solve_lp
from verify.solvers.options import check_limit, check_nonneg
from verify.solvers.qp import QPModel, QPResult, solve_qp
from verify.solvers.scip import scip_available, solve_scip

__all__ = [
    "Ball",
    "HighsLP",
    "LPResult",
    "QPModel",
    "QPResult",
    "SolveResult",
    "chebyshev_ball",
    "check_limit",
    "check_nonneg",
    "model_status",
    "new_highs",
    "scip_available",
    "solve_lp",
    "solve_model",
    "solve_qp",
    "solve_scip",
]
