r"""Activation regions of a ReLU network, the tightened union V~, Z_K and its boundary.

Stage ``regions`` of the pipeline: ``network -> regions -> level``. Everything here is exact
polyhedral geometry in floating point with named tolerances (:mod:`verify.numeric.tolerances`); LPs
(HiGHS through highspy, read by status) are used only where a vertex test cannot decide.

Enumeration (:func:`enumerate_regions`)
---------------------------------------
The full-dimensional activation regions inside the box ``B`` (cells that contain a ball of radius
``REGION_MIN_RADIUS``) are found by **layer-by-layer subdivision with double-description cell
splitting**, never by trying the :math:`2^n` sign vectors:

1. Start with one cell, the box, held in both representations: facets ``A x <= b`` (each with a
   source label) and vertices with their incidence (which rows are tight at which vertex).
2. Layer ``k``: inside a cell of layers ``1..k-1`` (pattern fixed, so the network is affine there)
   the pre-activations of layer ``k`` are affine, ``H x + beta``. The cell is split by the
   arrangement of these hyperplanes depth first: the signs ``V h + beta`` of *all* remaining
   hyperplanes at the cell's vertices are one matrix product; a hyperplane with no vertex beyond
   ``VERTEX_TOL`` on one side does not cross the cell and its sign is fixed for every descendant
   (never evaluated again); the first crossing one splits the cell.
3. A split (``cells.split``) is the double-description update: crossing edges are the pairs
   (negative vertex, positive vertex) whose common tight set is contained in no third vertex's
   (combinatorial adjacency, exact under degeneracy); each gives one new vertex. No LP.
   Rows tight at fewer than ``d`` vertices are dropped on the way.
4. After each layer a cell is kept when the vertex centroid is at least ``REGION_MIN_RADIUS`` from
   every row (no LP); otherwise a Chebyshev LP decides (slivers are rare).
5. At the end each region's rows are reduced to facets: tight at ``>= d`` vertices spanning
   ``d - 1`` dimensions (a rank test, needed for ``d >= 4``), duplicates (equal tight sets)
   removed. The interior point is the vertex centroid (or the Chebyshev centre), at distance
   ``>= REGION_MIN_RADIUS`` from every facet.

Degeneracy: zero-valued vertices belong to both children and become tight at the new row;
coincident hyperplanes never cross a cell after the first has split it (one region per side);
a hyperplane through a corner or along a face does not cross; a zero row ``w = 0`` (or a deeper
pre-activation whose composed coefficients cancel to zero, up to ``REGION_ZERO_COEF_TOL`` of the
magnitudes summed) never crosses and is active iff its constant is > 0: an identically zero
pre-activation counts as **inactive** (contract), giving one region, not two.

Why this design (measured with ``bench/bench_regions.py``, seed 0, 2 shared cores): one hidden
layer, weights and biases N(0,1)/sqrt(fan_in), box ``[-1,1]^d``. ``d = 4``: n = 16 gives 732
regions in 0.31 s against 100 s for brute force with one LP per sign vector (scipy/HiGHS, about
650 LPs/s), 324 times faster; n = 32 gives 11219 regions in 3.6 s. ``d = 2, 3``, n = 16: 7000 and
1700 times faster. An LP-based splitter needs at least one LP per (cell, crossing hyperplane)
pair, about 0.2 ms each even with highspy directly (1.2 ms through ``linprog``), which alone would
cost more than the whole vertex-based run. The vertex count of a cell grows quickly with ``d``, so
this design targets the low input dimensions of the method (2 to 5).

Tightened union and Z_K
-----------------------
:func:`tightened_union` cuts each region by ``|c x + c0| <= bound`` (the same vertex update),
keeping the region constraints that the paper's eq:unionOriginal omits. :func:`zk_union` builds
``Z_K = {z : (z, Kz) in V~}`` from the map ``T`` (network input ``= T z``, see
:func:`flat_to_input_map`) by enumerating the composed network on the slice of the workspace
in the row space of ``T`` (pieces are cylinders along ``ker T``, unbounded when the network and
``K`` ignore a direction). Pieces with an empty interior are dropped, which only shrinks the set
(conservative). :func:`boundary_facets` returns the parts of the pieces' facets that are not
covered by a neighbouring piece, computed exactly by splitting each facet by the neighbours'
constraints (facets shared by two pieces of the union are not boundary, METHOD.md).
"""

from verify.regions.enumerate import enumerate_regions
from verify.regions.polytope import BoundaryFacet, Polytope, Region
from verify.regions.union import (
    boundary_facets,
    flat_to_input_map,
    remove_redundant_rows,
    tightened_union,
    zk_union,
)

__all__ = [
    "BoundaryFacet",
    "Polytope",
    "Region",
    "boundary_facets",
    "enumerate_regions",
    "flat_to_input_map",
    "remove_redundant_rows",
    "tightened_union",
    "zk_union",
]
