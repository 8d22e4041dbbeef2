"""Every numerical tolerance of the toolkit, named, with the direction that is safe.

Pass these down as keyword defaults; never read them as module globals inside algorithms, so that a
caller (or a test seeding a fault) can change one for one call.
"""

from __future__ import annotations

# --- Linear programming / geometry -------------------------------------------------------------
#: Primal feasibility tolerance given to HiGHS. Smaller is safer (and slower).
LP_FEASIBILITY_TOL = 1e-9
#: A cell counts as full-dimensional when it contains a ball of at least this radius (in the
#: input units of the network). Smaller counts more slivers; the contract counts regions with
#: non-empty interior, so this only decides for cells thinner than floating point can tell.
REGION_MIN_RADIUS = 1e-7
#: A hyperplane value within this (relative to the row norm) of zero at a vertex counts as zero.
#: Used by the vertex-based splitter; larger merges near-coincident vertices.
VERTEX_TOL = 1e-9

# --- Mixed-integer programming ------------------------------------------------------------------
#: HiGHS defaults to mip_rel_gap = 1e-4 and mip_abs_gap = 1e-6, which are not proofs. Zero is safe.
MIP_REL_GAP = 0.0
MIP_ABS_GAP = 0.0
#: Integrality tolerance for binaries read back from a MIP solution (smaller is safer).
MIP_INTEGRALITY_TOL = 1e-9

# --- Bounds --------------------------------------------------------------------------------------
#: Outward padding added to LP-tightened neuron bounds before they become big-M constants.
#: Larger is safer (a big-M that is too small cuts off feasible points); the relaxation weakens
#: only slightly.
BIGM_PAD = 1e-7
#: A neuron whose upper bound is below -STABLE_TOL is proven inactive, above +STABLE_TOL proven
#: active (no binary). Larger is safer.
STABLE_TOL = 1e-9

# --- bounds/milp ---------------------------------------------------------------------------------
#: Padding on neuron bounds obtained from a MILP dual bound (absolute, and relative to the bound's
#: magnitude). A HiGHS MIP dual bound is a floating-point value, not a rigorous one (unlike the LP
#: bounds, which are re-derived from the duals with rounding-error control). Larger is safer.
MILP_BOUND_PAD = 1e-6
#: The output at a MILP arg point, re-evaluated with ``net.forward``, may differ from the MILP
#: objective by at most this (times 1 + |objective|) before the result is flagged 'inaccurate'.
#: Smaller is safer (flags more solves).
MILP_POINT_TOL = 1e-6
#: Primal feasibility tolerance of HiGHS in a MIP (``mip_feasibility_tolerance``, default 1e-6),
#: which also bounds how far a binary may sit from 0/1 (times the big-M). Smaller is safer.
MIP_FEASIBILITY_TOL = 1e-9

# --- gains ---------------------------------------------------------------------------------------
#: Significant digits kept in each published entry of P and K when the exact value is not a short
#: decimal (per entry, relative: the graded scaling of Brunovsky gains keeps small entries exact
#: to the same relative accuracy). Soundness never rests on this: every published gain is
#: re-validated exactly; more digits only keeps the gain closer to what was computed.
GAIN_DIGITS = 12
#: An exact rational entry with a finite decimal expansion of at most this many significant
#: digits is published as-is (no rounding). Larger keeps more gains exact, with longer strings.
GAIN_EXACT_MAX_DIGITS = 40
#: Relative design margin on kappa for an LMI gain that must be rounded: the LMI is solved at
#: kappa (1 + margin) so that the rounded gain still satisfies it at kappa. Retries multiply it by
#: 10 up to LMI_KAPPA_MARGIN_MAX. Larger is safer against rounding, smaller keeps the optimum.
LMI_KAPPA_MARGIN = 1e-6
LMI_KAPPA_MARGIN_MAX = 1e-2
#: Relative back-off of a published decay rate below the largest rate the (rounded) P, K certify,
#: for LQR / Lyapunov / MPC gains. Larger is safer (a smaller kappa is easier to validate).
DECAY_KAPPA_BACKOFF = 1e-3
#: Significant digits of an automatically chosen kappa (always rounded down, which is safe).
KAPPA_DIGITS = 3
#: delta in M = Q + K*'RK* + delta I (Proposition 3, eq:MatrixM_MPC), absolute. Larger gives the
#: exact check of the terminal-cost inequality more room (safer against rounding); as delta -> 0,
#: P* tends to the Riccati solution (the least conservative terminal cost).
MPC_DELTA = 1e-2

# --- regions -------------------------------------------------------------------------------------
#: A composed pre-activation coefficient (or constant) whose magnitude is at most this times the
#: sum of the magnitudes of the products it is made of counts as exactly zero (cancellation residue).
#: This decides the contract's identically-zero convention (such a neuron is inactive on the region)
#: and is a convention, not a safety margin; with weights exact in binary the sums are exact anyway.
REGION_ZERO_COEF_TOL = 1e-12
#: Cap on Chebyshev radii (input units). Keeps the LP bounded on unbounded polyhedra (Z_K pieces);
#: it only has to exceed the radius thresholds it is compared with (REGION_MIN_RADIUS).
REGION_RADIUS_CAP = 1.0
#: Two unit-normalised rows (normal, offset) denote the same hyperplane when they differ by at most
#: this. Used to find the neighbour across a facet of Z_K. Smaller is safer: a missed neighbour only
#: adds boundary (a smaller, still sound level); a false match could hide boundary, but the covered
#: part is still computed by intersecting with the neighbour, so the error is confined to this width.
REGION_MATCH_TOL = 1e-9
#: Relative singular-value threshold of the affine-rank test deciding that the vertices on a row span
#: a facet (d - 1 dimensions). Larger calls fewer rows facets.
REGION_FACET_RANK_TOL = 1e-9
#: The MILP for max f (min f) gets the valid cut f >= s - margin (f <= s + margin), s the best
#: sampled value; margin = this * (1 + |s|) covers the rounding of the sampled forward pass.
#: Larger is safer (the cut is then weaker).
INCUMBENT_CUT_MARGIN = 1e-6
