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
