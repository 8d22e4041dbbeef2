"""Every numerical tolerance of the toolkit, named, with the direction that is safe.

Pass these down as keyword defaults; never read them as module globals inside algorithms, so that a
caller (or a test seeding a fault) can change one for one call.
"""

from __future__ import annotations

# --- Linear programming / geometry -------------------------------------------------------------
#: Primal feasibility tolerance given to HiGHS. Smaller is safer (and slower).
LP_FEASIBILITY_TOL = 1e-9
#: The tolerance the training's Chebyshev refit retries an LP with when HiGHS fails at
#: :data:`LP_FEASIBILITY_TOL` (HiGHS's own default). The refit is no proof: every candidate is judged
#: by its error on the validation points, computed afresh. A 3-32-1 Quad1D refit LP of 6,520 points
#: ended in an error ("Not Set") at 1e-9 and solved at 1e-8 and 1e-7.
REFIT_LP_RETRY_TOL = 1e-7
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

# --- gains (floating-point design steps) ---------------------------------------------------------
#: Largest Frobenius norm of the CARE residual ``A'X + XA - XBR^-1B'X + Q`` (relative to
#: 1 + ||X||_F) accepted from scipy's solver in an LQR or MPC design. Smaller is stricter (more
#: designs refused as inaccurate); soundness never rests on it: the published gain is validated
#: exactly.
CARE_RESIDUAL_TOL = 1e-8

# --- direct (box branch and bound on phi_u) ------------------------------------------------------
#: Bisection depth cap per coordinate of the direct box tree. With DIRECT_ROOT_MANTISSA_BITS-bit
#: root half-widths every midpoint is an exact double while bits + depth <= 53 (a replay needs
#: exact midpoints). Smaller is safer for that bound; larger allows finer boxes (a box at the cap
#: is left open: inconclusive, never unsound).
DIRECT_MAX_DEPTH = 44
#: Mantissa bits of the direct root box's half-widths (rounded up, so the root still contains the
#: ellipsoid: checked exactly). More bits fit the ellipsoid tighter and leave fewer for depth.
DIRECT_ROOT_MANTISSA_BITS = 8
#: Working precision (bits) of the arb re-evaluation of a direct counterexample. Higher is safer
#: against a candidate too close to the constraint to separate (it is then not reported).
DIRECT_HIGH_PRECISION = 200
#: Relative outward pushes tried in turn on a ray-cast boundary point until it is a proven
#: counterexample. Smaller pushes keep the refuted level tighter; every pushed point is
#: re-evaluated rigorously, so none is unsafe.
DIRECT_RAY_PUSH = (1e-12, 1e-11, 1e-10, 1e-9, 1e-8, 1e-7, 1e-6, 1e-5)

# --- epsilon (the approximation error bound) ----------------------------------------------------
#: Relative margin between the largest rigorous leaf bound and the published epsilon. It covers
#: what the kernel computes differently (decimal weights read from JSON instead of the binary
#: doubles, rounding of a different evaluation order). Larger is safer (and looser).
EPSILON_MARGIN = 1e-6
#: Significant decimal digits of the published epsilon (always rounded up, which is safe). More
#: keeps it tighter, with a longer string.
EPSILON_DIGITS = 6
#: Relative back-off of the published witness value (the lower end of the bracket) below its
#: rigorous lower bound (covers the kernel's decimal weights). Larger is safer.
EPSILON_WITNESS_BACKOFF = 1e-12
#: A neuron whose floating-point pre-activation bounds lie within this (relative to the size of
#: the terms) of zero is treated as unstable in the Clarke enclosure, so that ours is never
#: tighter than the kernel's exact classification. Larger is safer (and looser).
EPSILON_CLARKE_STABLE_TOL = 1e-9
#: Relative margin of the floating-point steering: a box is kept as a leaf only if its float
#: bound times (1 + this) is below the threshold, so that the rigorous re-evaluation (which
#: differs by about 1e-7 relative) seldom needs a repair split. Soundness never rests on it (every
#: leaf is re-evaluated rigorously); larger costs a few more leaves, smaller a few more repairs.
EPSILON_STEER_MARGIN = 1e-6
#: arb precision (bits) of the rigorous leaf evaluation: the kernel's (verify.check.kernel). Any
#: precision is sound (arb rounds outward); fewer bits than the kernel's would make our bounds
#: looser than what the kernel recomputes, more would let them be tighter (then rejected).
EPSILON_KERNEL_PREC = 64
#: Deepest bisection level per input of the certified box tree. Boxes this thin that still fail
#: are left as they are (the bound is still certified, just looser). Larger refines further.
EPSILON_MAX_LEVEL = 50
#: Absolute and relative margins on a MILP-based box bound before a claimed epsilon counts as
#: verified by the counterexample search: the MILP's dual bound and the tilted network's constants
#: are floating-point values. Larger is safer (fewer claims verified).
EPSILON_MILP_MARGIN_ABS = 1e-9
EPSILON_MILP_MARGIN_REL = 1e-7
#: A sampled or MILP point whose float error exceeds claim * (1 - this) is re-evaluated rigorously
#: as a possible counterexample. Soundness never rests on it (a refutation is always the rigorous
#: re-evaluation); larger re-evaluates more points.
EPSILON_CANDIDATE_SLACK = 1e-9

# --- level (per-region QPs and MIQP branch and bound, verify.level) ---------------------------
#: Relative tolerance below which a lower bound counts as reaching the incumbent (pruning).
#: Smaller is more exact (safer); the qp and miqp methods agree to about 1e-10 relative with it.
LEVEL_PRUNE_RTOL = 1e-12
#: A relaxed binary within this of 0 or 1 counts as integral (then the leaf is re-solved with the
#: binaries fixed, so the value reported is that of a point of the exact encoding). Smaller is safer.
LEVEL_INTEGRAL_TOL = 1e-9
#: A witness re-evaluated with the forward pass may miss the bound by this much (absolute, in
#: network output units) before the result is flagged as numerically doubtful. Smaller is safer
#: (more flags); the flag is diagnostic, the certificate's proof does not rest on it.
LEVEL_WITNESS_TOL = 1e-7
