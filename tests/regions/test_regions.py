"""Tests of verify.regions: exact enumeration against brute force, geometry of the regions,
the tightened union, Z_K and its boundary."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

from verify.numeric import tolerances
from verify.errors import DimensionError, InputError, SolverError
from verify.network import ReluNetwork
from verify.regions import (
    BoundaryFacet,
    Polytope,
    Region,
    boundary_facets,
    enumerate_regions,
    flat_to_input_map,
    remove_redundant_rows,
    tightened_union,
    zk_union,
)

from tests.oracles import brute_force_patterns
from tests.strategies import box_unions, boxes, networks, zk_problems


def net_of(inputs, *layers) -> ReluNetwork:
    return ReluNetwork(
        inputs=tuple(inputs),
        weights=tuple(np.array(W, dtype=float) for W, _ in layers),
        biases=tuple(np.array(b, dtype=float) for _, b in layers),
    )


def assert_matches_oracle(net, lo, hi, *, prune=True):
    regions = enumerate_regions(net, lo, hi)
    patterns = [r.pattern for r in regions]
    expected = brute_force_patterns(net, lo, hi, prune=prune)
    assert len(set(patterns)) == len(patterns), "a pattern was enumerated twice"
    assert set(patterns) == set(expected)
    return regions


def in_union(pieces, X, tol=1e-9):
    X = np.atleast_2d(X)
    if not pieces:
        return np.zeros(len(X), dtype=bool)
    return np.any([p.contains(X, tol) for p in pieces], axis=0)


def row_is_irredundant(A, b, i, margin=1e-9):
    """LP tightening check: dropping row i lets a_i x exceed b_i."""
    others = np.delete(np.arange(len(A)), i)
    res = linprog(-A[i], A_ub=np.vstack([A[others], A[i]]), b_ub=np.r_[b[others], b[i] + 1.0],
                  bounds=[(None, None)] * A.shape[1], method="highs")
    assert res.status == 0, res.message
    return -res.fun > b[i] + margin


# ---------------------------------------------------------------------------------------------------
# Enumeration = brute force
# ---------------------------------------------------------------------------------------------------
@given(st.data())
def test_enumeration_matches_brute_force(data):
    net = data.draw(networks())
    lo, hi = data.draw(boxes(net.n_inputs))
    assert_matches_oracle(net, lo, hi)


@settings(max_examples=30)
@given(st.data())
def test_enumeration_matches_brute_force_origin_boxes(data):
    net = data.draw(networks(max_inputs=4, max_hidden=10))
    lo, hi = data.draw(boxes(net.n_inputs, contain_origin=True))
    assert_matches_oracle(net, lo, hi)


@settings(max_examples=30)
@given(st.data(), st.sampled_from([0.05, 0.1, 0.2]))
def test_large_radius_threshold_goes_through_the_lp_path(data, radius):
    # with a large threshold the vertex-centroid test often fails and the Chebyshev LP decides
    net = data.draw(networks(max_hidden=8))
    lo, hi = data.draw(boxes(net.n_inputs))
    patterns = {r.pattern for r in enumerate_regions(net, lo, hi, min_radius=radius)}
    assert patterns == set(brute_force_patterns(net, lo, hi, min_radius=radius, prune=True))


def test_solver_failure_is_an_error_not_an_empty_cell(monkeypatch):
    # seeded fault: a Chebyshev LP that fails must raise, never drop a region as "empty"
    from verify.solvers import lp as _lp

    net = net_of(("z1", "v"), ([[1, 1], [1, -1]], [0, 0]), ([[1, 1]], [0]))
    monkeypatch.setattr(_lp, "solve_lp", lambda *a, **k: _lp.LPResult("time_limit", message="Time limit reached"))
    with pytest.raises(SolverError, match="Time limit reached"):
        enumerate_regions(net, *BOX2, min_radius=0.9)  # the centroid test fails: an LP is needed


def test_lp_after_another_highs_instance_set_its_thread_count():
    # regression (found in the full suite): HiGHS keeps one global scheduler per process; our LP
    # object used to set threads=1, and every run after another instance had started the scheduler
    # with another count ended with status "Not Set", which dropped cells as empty
    import highspy

    from verify.solvers.lp import chebyshev_ball

    h = highspy._Highs()
    h.setOptionValue("output_flag", False)
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = 1, 0
    lp.col_cost_, lp.col_lower_, lp.col_upper_ = np.array([1.0]), np.array([0.0]), np.array([1.0])
    h.passModel(lp)
    h.setOptionValue("threads", 2)
    h.run()
    ball = chebyshev_ball(np.vstack([np.eye(2), -np.eye(2)]), np.ones(4))
    assert ball.status == "optimal" and ball.radius == pytest.approx(1.0)


@settings(max_examples=25)
@given(st.data())
def test_pruned_oracle_equals_plain_oracle(data):
    net = data.draw(networks(max_hidden=6))
    lo, hi = data.draw(boxes(net.n_inputs))
    assert set(brute_force_patterns(net, lo, hi, prune=True)) == set(brute_force_patterns(net, lo, hi))


# ---------------------------------------------------------------------------------------------------
# Geometry of the regions
# ---------------------------------------------------------------------------------------------------
@given(st.data())
def test_points_lie_in_exactly_one_region_with_the_forward_pass(data):
    net = data.draw(networks())
    lo, hi = data.draw(boxes(net.n_inputs))
    regions = enumerate_regions(net, lo, hi)
    X = np.random.default_rng(0).uniform(lo, hi, size=(1500, net.n_inputs))
    A = np.vstack([r.polytope.A for r in regions])
    b = np.concatenate([r.polytope.b for r in regions])
    dist = np.abs(X @ A.T - b) / np.linalg.norm(A, axis=1)
    X = X[dist.min(axis=1) > 1e-9]  # up to measure zero
    inside = np.array([np.all(X @ r.polytope.A.T <= r.polytope.b, axis=1) for r in regions])
    assert np.all(inside.sum(axis=0) == 1)
    which = inside.argmax(axis=0)
    values = np.array([regions[k].value(x) for k, x in zip(which, X)])
    np.testing.assert_allclose(values, net.forward(X), rtol=1e-9, atol=1e-9)
    for k, x in zip(which[:200], X[:200]):
        assert tuple(net.pattern(x)) == regions[k].pattern


@given(st.data())
def test_region_volumes_sum_to_box_volume(data):
    net = data.draw(networks())
    lo, hi = data.draw(boxes(net.n_inputs))
    regions = enumerate_regions(net, lo, hi)
    if net.n_inputs == 1:
        vols = [np.ptp(r.vertices[:, 0]) for r in regions]
    else:
        vols = [ConvexHull(r.vertices).volume for r in regions]
    assert sum(vols) == pytest.approx(float(np.prod(hi - lo)), rel=1e-9)


@settings(max_examples=30)
@given(st.data())
def test_rows_are_facets_and_interior_points_are_inside(data):
    net = data.draw(networks(max_hidden=8))
    lo, hi = data.draw(boxes(net.n_inputs))
    for r in enumerate_regions(net, lo, hi):
        P = r.polytope
        assert len(P.labels) == P.n_rows
        for i in range(P.n_rows):
            assert row_is_irredundant(P.A, P.b, i), (P.labels[i], P.A, P.b)
        assert np.all(P.slack(r.interior_point) >= tolerances.REGION_MIN_RADIUS)
        assert np.all(P.contains(P.vertices, 1e-9))
        assert np.all(P.contains(r.vertices) & np.all(r.vertices >= lo - 1e-12, axis=1) & np.all(r.vertices <= hi + 1e-12, axis=1))


# ---------------------------------------------------------------------------------------------------
# Named degenerate cases
# ---------------------------------------------------------------------------------------------------
BOX2 = (np.array([-1.0, -1.0]), np.array([1.0, 1.0]))


def test_zero_weight_rows_follow_the_constant():
    # neuron 1: w = 0, b > 0 (active); neuron 2: w = 0, b = 0 (identically zero: inactive); neuron 3: inactive
    net = net_of(("z1", "v"), ([[1, 0], [0, 0], [0, 0], [0, 0]], [0, 0.5, 0, -0.5]), ([[1, 1, 1, 1]], [0]))
    regions = assert_matches_oracle(net, *BOX2, prune=False)
    assert sorted(r.pattern for r in regions) == [(False, True, False, False), (True, True, False, False)]


def test_coincident_hyperplanes_give_one_split():
    # x + y = 0 three times (scaled, reversed), plus a parallel shifted copy
    net = net_of(("z1", "v"), ([[1, 1], [2, 2], [-1, -1], [1, 1]], [0, 0, 0, 0.25]), ([[1, -1, 1, 1]], [0]))
    regions = assert_matches_oracle(net, *BOX2, prune=False)
    assert len(regions) == 3
    for r in regions:  # the coincident copies never add a second facet on the same hyperplane
        normals = r.polytope.A / np.linalg.norm(r.polytope.A, axis=1, keepdims=True)
        assert len(np.unique(np.round(np.c_[normals, r.polytope.b / np.linalg.norm(r.polytope.A, axis=1)], 12), axis=0)) == r.polytope.n_rows


@pytest.mark.parametrize(
    "w, b, count",
    [
        ([1, 1], -2, 1),  # touches the corner (1, 1) only
        ([1, 1], 0, 2),  # through the corners (-1, 1) and (1, -1)
        ([1, 0], -1, 1),  # along the face x = 1
        ([1, 0], 1, 1),  # along the face x = -1 (active everywhere)
        ([0.25, 0.25], -0.5, 1),  # the corner again, scaled
    ],
)
def test_hyperplane_through_corner_or_face(w, b, count):
    net = net_of(("z1", "v"), ([w], [b]), ([[1]], [0]))
    regions = assert_matches_oracle(net, *BOX2, prune=False)
    assert len(regions) == count
    for r in regions:
        assert len(r.vertices) >= 3


def test_layer2_identically_zero_neuron_is_inactive():
    # layer 1: h0 = h1 = relu(x); layer 2: n0 = h0 - h1 == 0, n1 = h0 + h1, n2 = h0 - h1 + 0.5 == 0.5
    net = net_of(("z1", "v"), ([[1, 0], [1, 0]], [0, 0]), ([[1, -1], [1, 1], [1, -1]], [0, 0, 0.5]), ([[1, 1, 1]], [0]))
    regions = assert_matches_oracle(net, *BOX2, prune=False)
    assert sorted(r.pattern for r in regions) == [
        (False, False, False, False, True),  # x < 0: n1 is identically zero there
        (True, True, False, True, True),
    ]


def test_layer2_hyperplane_on_a_layer1_hyperplane_and_a_box_face():
    # n0 = relu(x) - relu(-x) = x is zero on layer 1's hyperplane; n1 = relu(x) - 1 vanishes on x = 1
    net = net_of(("z1", "v"), ([[1, 0], [-1, 0]], [0, 0]), ([[1, -1], [1, 0]], [0, -1]), ([[1, 1]], [0]))
    assert_matches_oracle(net, *BOX2, prune=False)


def test_one_dimensional_input():
    net = net_of(("v",), ([[1], [-1], [2], [0]], [0.5, 0.5, -0.5, 1]), ([[1, 1, 1, 1]], [0]))
    regions = assert_matches_oracle(net, np.array([-1.0]), np.array([1.0]), prune=False)
    assert len(regions) == 4


def test_progress_callback_sees_every_cell():
    net = net_of(("z1", "v"), ([[1, 1], [1, -1]], [0, 0]), ([[1, 1], [1, -1]], [0, 0.5]), ([[1, 1]], [0]))
    calls = []
    regions = enumerate_regions(net, *BOX2, progress=lambda *a: calls.append(a))
    assert calls[0] == (0, 1, 1) and calls[-1][0] == 1 and calls[-1][1] == calls[-1][2]
    assert len(regions) >= 4


def test_box_with_empty_interior_has_no_regions():
    net = net_of(("z1", "v"), ([[1, 1]], [0]), ([[1]], [0]))
    assert enumerate_regions(net, [0, -1], [0, 1]) == []


def test_four_inputs_degenerate_face_rank():
    # d = 4: faces with >= d vertices that are not facets must be removed (rank test)
    W = np.array([[1, 1, 0, 0], [1, -1, 0, 0], [0, 0, 1, 1], [1, 1, 1, 1]], dtype=float)
    net = net_of(("z1", "z2", "z3", "v"), (W, [0, 0, 0, -2]), ([[1, 1, 1, 1]], [0]))
    lo, hi = -np.ones(4), np.ones(4)
    regions = assert_matches_oracle(net, lo, hi, prune=False)
    for r in regions:
        P = r.polytope
        assert all(row_is_irredundant(P.A, P.b, i) for i in range(P.n_rows))


# ---------------------------------------------------------------------------------------------------
# Data, errors
# ---------------------------------------------------------------------------------------------------
def test_region_round_trip_and_read_only():
    net = net_of(("z1", "v"), ([[1, 1], [1, -1]], [0, 0.25]), ([[1, -2]], [0.5]))
    regions = enumerate_regions(net, *BOX2)
    for r in regions:
        s = Region.from_dict(r.to_dict())
        assert s.pattern == r.pattern and s.sources == r.sources and s.c0 == r.c0
        np.testing.assert_array_equal(s.polytope.A, r.polytope.A)
        np.testing.assert_array_equal(s.vertices, r.vertices)
        with pytest.raises(ValueError, match="read-only"):
            r.polytope.A[0, 0] = 5.0
        with pytest.raises(ValueError, match="read-only"):
            r.c[0] = 1.0
        assert set(r.sources) <= {"neuron:0", "neuron:1", "lower:0", "upper:0", "lower:1", "upper:1"}
    p = Polytope([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]], [1, 1, 1, 1])
    np.testing.assert_allclose(p.interior_point, [0, 0], atol=1e-9)
    assert p.contains([0.5, 0.5]) and not p.contains([1.5, 0.0])
    assert Polytope([[1.0], [-1.0]], [0, 0]).interior_point is None


def test_errors_name_the_argument():
    net = net_of(("z1", "v"), ([[1, 1]], [0]), ([[1]], [0]))
    with pytest.raises(DimensionError, match=r"box.lower: expected 2 entries"):
        enumerate_regions(net, [0], [1, 1])
    with pytest.raises(InputError, match=r"lower\[1\] = 2.0 exceeds upper\[1\] = 1.0"):
        enumerate_regions(net, [0, 2], [1, 1])
    with pytest.raises(InputError, match="finite"):
        enumerate_regions(net, [0, np.nan], [1, 1])
    with pytest.raises(InputError, match="min_radius"):
        enumerate_regions(net, [0, 0], [1, 1], min_radius=-1)
    with pytest.raises(InputError, match="'z3' is not v or one of z1..z2"):
        flat_to_input_map(("z3", "v"), [1, 2])
    with pytest.raises(DimensionError, match="input_map: expected 2 x n"):
        zk_union(net, [-1, -1], [1, 1], np.eye(3), 1.0)
    with pytest.raises(InputError, match="bound: expected a finite number"):
        tightened_union([], float("nan"))
    with pytest.raises(DimensionError, match="polytope.b: expected 2 entries"):
        Polytope(np.eye(2), [1.0])


def test_flat_to_input_map():
    T = flat_to_input_map(("z2", "z3", "v"), [-1, -2, -3])
    np.testing.assert_array_equal(T, [[0, 1, 0], [0, 0, 1], [-1, -2, -3]])


# ---------------------------------------------------------------------------------------------------
# Tightened union
# ---------------------------------------------------------------------------------------------------
@given(st.data())
def test_tightened_union_is_exactly_the_tightened_set(data):
    net = data.draw(networks(max_hidden=8))
    lo, hi = data.draw(boxes(net.n_inputs))
    bound = data.draw(st.integers(1, 12)) / 4
    regions = enumerate_regions(net, lo, hi)
    pieces = tightened_union(regions, bound)
    X = np.random.default_rng(1).uniform(lo, hi, size=(1500, net.n_inputs))
    f = net.forward(X)
    pre = np.hstack(net.pre_activations(X))
    clear = (np.abs(np.abs(f) - bound) > 1e-6) & (np.abs(pre).min(axis=1) > 1e-6)
    assert np.array_equal(in_union(pieces, X[clear]), np.abs(f[clear]) <= bound)
    # each piece keeps its region's constraints and respects the bound at its vertices
    for P in pieces:
        V = P.vertices
        assert V is not None and np.all(np.abs(net.forward(V)) <= bound + 1e-9)
        assert np.all(P.contains(V)) and np.all(P.slack(V.mean(axis=0)) > 0)


def test_slab_without_region_constraints_is_unsound():
    # the paper's eq:unionOriginal: the slab of a pattern alone contains points outside V~
    net = net_of(("z1", "v"), ([[1, 0], [0, 1]], [0, 0]), ([[1, 1]], [0]))
    regions = enumerate_regions(net, *BOX2)
    both = next(r for r in regions if r.pattern == (True, True))
    x = np.array([-1.0, 1.0])  # in the slab |x + y| <= 0.5 of pattern (T, T), not in that cell
    assert abs(both.value(x)) <= 0.5 and net.forward(x) == 1.0
    pieces = tightened_union(regions, 0.5)
    assert not in_union(pieces, x)[0]
    for P in pieces:
        assert np.abs(net.forward(P.vertices)).max() <= 0.5 + 1e-12


# ---------------------------------------------------------------------------------------------------
# Z_K and its boundary
# ---------------------------------------------------------------------------------------------------
def zk_truth(net, lo, hi, T, bound, Z):
    X = Z @ T.T
    f = net.forward(X)
    inbox = np.all((X >= lo) & (X <= hi), axis=1)
    pre = np.hstack(net.pre_activations(X))
    margin = np.minimum(np.abs(np.abs(f) - bound), np.minimum(np.abs(X - lo), np.abs(X - hi)).min(axis=1))
    clear = (margin > 1e-6) & (np.abs(pre).min(axis=1) > 1e-6)
    return inbox & (np.abs(f) <= bound), clear


@settings(max_examples=40)
@given(zk_problems())
def test_zk_union_is_exactly_z_k(problem):
    net, lo, hi, K, bound = problem
    T = flat_to_input_map(net.inputs, K)
    pieces = zk_union(net, lo, hi, T, bound)
    Z = np.random.default_rng(2).uniform(-3, 3, size=(2000, len(K)))
    truth, clear = zk_truth(net, lo, hi, T, bound, Z)
    assert np.array_equal(in_union(pieces, Z[clear]), truth[clear])


def facet_points(P, a, beta, rng, box=3.0, n=400):
    """Random points of the facet {a z = beta} ∩ P (projection of points of a box, kept if in P)."""
    Z = rng.uniform(-box, box, size=(n, P.dim))
    Z = Z - np.outer(Z @ a - beta, a)
    return Z[P.contains(Z, 1e-9)]


def check_boundary(pieces, facets, rng, *, box=3.0, delta=1e-6, margin=1e-4):
    """Sampled facet points: a point is on a returned boundary part iff just outside it is not in
    the union (points near other hyperplanes are skipped); boundary parts' own points likewise."""
    rows = [(P.A / np.linalg.norm(P.A, axis=1, keepdims=True), P.b / np.linalg.norm(P.A, axis=1)) for P in pieces if P.n_rows]
    checked = 0
    for bf in facets:
        assert bf.radius >= tolerances.REGION_MIN_RADIUS
        p = bf.point
        assert in_union(pieces, p - delta * bf.normal)[0]
        if bf.radius > margin and _clear_of_other_hyperplanes(p, bf.normal, bf.offset, rows, margin):
            assert not in_union(pieces, p + delta * bf.normal)[0]
    for i, P in enumerate(pieces):
        for r in range(P.n_rows):
            nrm = np.linalg.norm(P.A[r])
            a, beta = P.A[r] / nrm, P.b[r] / nrm
            mine = [bf for bf in facets if bf.piece == i and np.allclose(bf.normal, a) and abs(bf.offset - beta) < 1e-9]
            for p in facet_points(P, a, beta, rng, box=box):
                if not _clear_of_other_hyperplanes(p, a, beta, rows, margin):
                    continue
                covered = bool(in_union(pieces, p + delta * a)[0])
                assert in_union(pieces, p - delta * a)[0]
                on_boundary = any(bf.contains(p, 1e-9) for bf in mine)
                assert covered != on_boundary, (i, r, P.labels[r] if P.labels else r, p)
                checked += 1
    return checked


@settings(max_examples=40)
@given(zk_problems(max_hidden=5))
def test_boundary_facets_are_exactly_the_uncovered_facet_parts(problem):
    net, lo, hi, K, bound = problem
    T = flat_to_input_map(net.inputs, K)
    pieces = zk_union(net, lo, hi, T, bound)
    facets = boundary_facets(pieces)
    check_boundary(pieces, facets, np.random.default_rng(3))
    # the vertex fast path (face-to-face facets settled without LPs) agrees with the LP path
    bare = [Polytope(P.A, P.b, P.labels) for P in pieces]
    assert sorted((f.piece, f.row) for f in boundary_facets(bare)) == sorted((f.piece, f.row) for f in facets)


@settings(max_examples=30)
@given(box_unions())
def test_boundary_of_unions_with_partial_sharing(leaves):
    # k-d subdivisions: facets covered fully, partly, or by several neighbours (T-junctions)
    pieces = [square_nd(lo, hi) for lo, hi in leaves]
    facets = boundary_facets(pieces)
    assert check_boundary(pieces, facets, np.random.default_rng(5), box=2.0) > 0
    # total boundary measure in 2-D: the perimeter of the union, from a fine grid count
    if pieces[0].dim == 2:
        length = sum(2 * bf.radius for bf in facets)
        assert length == pytest.approx(_perimeter(leaves), abs=1e-6)


def _clear_of_other_hyperplanes(p, a, beta, rows, margin):
    """``p`` is at least ``margin`` away from every row hyperplane other than ``a z = beta``."""
    for A, b in rows:
        d = np.abs(A @ p - b)
        same = (np.linalg.norm(np.abs(A) - np.abs(a), axis=1) < 1e-9) & (d < 1e-9)
        if np.any((d < margin) & ~same):
            return False
    return True


def square_nd(lo, hi):
    d = len(lo)
    I = np.eye(d)
    return Polytope(np.vstack([-I, I]), np.r_[-lo, hi], tuple(f"lower:{i}" for i in range(d)) + tuple(f"upper:{i}" for i in range(d)))


def _perimeter(leaves):
    """Perimeter of a union of quarter-grid rectangles in [0, 2]^2, by counting grid edges."""
    cells = np.zeros((8, 8), dtype=bool)
    for lo, hi in leaves:
        i0, j0 = (np.round(lo * 4)).astype(int)
        i1, j1 = (np.round(hi * 4)).astype(int)
        cells[i0:i1, j0:j1] = True
    padded = np.pad(cells, 1)
    edges = np.sum(padded[1:, :] != padded[:-1, :]) + np.sum(padded[:, 1:] != padded[:, :-1])
    return edges / 4


def square(x0, x1, y0, y1):
    return Polytope([[-1, 0], [1, 0], [0, -1], [0, 1]], [-x0, x1, -y0, y1], ("l", "r", "b", "t"))


def test_boundary_facet_covered_by_two_neighbours_is_not_boundary():
    P1, P2, P3 = square(0, 2, 0, 1), square(0, 1, 1, 2), square(1, 2, 1, 2)
    facets = boundary_facets([P1, P2, P3])
    # the union is the square [0,2]x[0,2]: 7 boundary segments (P1: left, right, bottom; P2 and P3:
    # outer side and top), none at y = 1 or on x = 1 above it, total length 8
    assert len(facets) == 7
    for bf in facets:
        assert not (abs(bf.normal[1]) == 1 and abs(bf.offset) == 1)
        assert not (abs(bf.normal[0]) == 1 and abs(bf.offset) == 1 and bf.point[1] > 1)
    assert sum(2 * bf.radius for bf in facets) == pytest.approx(8.0, rel=1e-6)


def test_boundary_facet_partly_covered_keeps_the_uncovered_part():
    P1, P2 = square(0, 2, 0, 1), square(0, 1, 1, 2)
    facets = boundary_facets([P1, P2])
    top = [bf for bf in facets if bf.piece == 0 and bf.label == "t"]
    assert len(top) == 1
    np.testing.assert_allclose(top[0].point, [1.5, 1.0], atol=1e-9)
    assert top[0].radius == pytest.approx(0.5)
    assert top[0].contains([1.9, 1.0]) and not top[0].contains([0.5, 1.0])
    Theta = top[0].as_polytope()
    assert Theta.contains([1.2, 1.0]) and not Theta.contains([1.2, 1.01]) and not Theta.contains([0.8, 1.0])
    assert BoundaryFacet.from_dict(top[0].to_dict()).contains([1.9, 1.0])


def test_zk_union_with_an_unseen_direction_is_a_cylinder():
    # inputs (z2, v) and K = [0, 1]: z1 is seen neither by the network nor by K
    net = net_of(("z2", "v"), ([[1, -1], [1, 1]], [0.25, -0.5]), ([[1, -1]], [0.25]))
    K = np.array([0.0, 1.0])
    T = flat_to_input_map(net.inputs, K)
    pieces = zk_union(net, [-1, -1], [1, 1], T, 0.75)
    assert pieces
    for P in pieces:
        assert np.all(P.A[:, 0] == 0) and P.vertices is None
        x = P.interior_point
        assert P.contains(x + [1e6, 0]) and P.contains(x - [1e6, 0])
    facets = boundary_facets(pieces)
    assert facets and all(bf.normal[0] == 0 for bf in facets)
    Z = np.random.default_rng(4).uniform(-5, 5, size=(2000, 2))
    truth, clear = zk_truth(net, np.array([-1, -1.0]), np.array([1, 1.0]), T, 0.75, Z)
    assert np.array_equal(in_union(pieces, Z[clear]), truth[clear])


def test_zk_union_identically_zero_after_composition():
    # inputs (z1, v), K = [1, 0]: v = z1, so the neuron z1 - v is identically zero on Z_K
    net = net_of(("z1", "v"), ([[1, -1], [1, 0]], [0, 0]), ([[1, 1]], [0]))
    pieces = zk_union(net, [-1, -1], [1, 1], flat_to_input_map(net.inputs, [1.0]), 0.5)
    assert len(pieces) == 2  # z1 in [-1, 0] (f = 0) and z1 in [0, 0.5] (f = z1)
    assert all(lab != "neuron:0" for P in pieces for lab in P.labels)


def test_remove_redundant_rows():
    P = Polytope([[1, 0], [1, 0], [0, 1], [-1, 0], [0, -1], [1, 1]], [1, 1, 1, 1, 1, 5])
    Q = remove_redundant_rows(P)
    assert Q.n_rows == 4
    U = Polytope([[1, 0], [2, 0], [0, 1]], [1, 3, 1])  # unbounded
    assert remove_redundant_rows(U).n_rows == 2


@pytest.mark.slow
@settings(max_examples=300)
@given(st.data())
def test_enumeration_matches_brute_force_many(data):
    net = data.draw(networks(max_inputs=4))
    lo, hi = data.draw(boxes(net.n_inputs))
    assert_matches_oracle(net, lo, hi)
