"""The door to the numerical solvers: HiGHS through Pyomo and highspy (:mod:`.highs`), convex QPs
and LPs with highspy and the Clarabel fallback (:mod:`.qp`), small LPs for polytopes
(:mod:`.lp`). The rest of the toolkit sees plain results (status, value, point, bound), never a
solver object; statuses are read from termination conditions, gaps are set to 0.
"""
