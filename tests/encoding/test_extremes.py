"""Exact output range: MILP extremes against sampling, the exact 1-D maximum, brute force over
sign vectors and (when available) the region enumeration; seeded faults (a shrunken big-M, a
time limit, an inaccurate solver value) and error paths."""

from __future__ import annotations

import dataclasses
import itertools
import json
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from tests.strategies import boxes, networks
from verify.bounds import NeuronBounds, interval_bounds, lp_tightened_bounds
from verify.errors import DimensionError, InputError
from verify.encoding import extremes
from verify.encoding.extremes import (
    ExtremeResult,
    RangeResult,
    best_sample,
    network_extreme,
    neuron_extreme,
    output_range,
)
from verify.network import ReluNetwork

TOL = 1e-6  # solver feasibility tolerances, gap 0


def sample(lo: np.ndarray, hi: np.ndarray, n: int = 2000, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    d = lo.size
    corners = np.array([[hi[i] if (c >> i) & 1 else lo[i] for i in range(d)] for c in range(2**d)])
    return np.vstack([corners, rng.uniform(lo, hi, size=(n, d))])


def random_net(sizes: list[int], seed: int) -> ReluNetwork:
    rng = np.random.default_rng(seed)
    W = [rng.normal(size=(o, i)) / np.sqrt(i) for i, o in zip(sizes[:-1], sizes[1:])]
    b = [rng.normal(size=o) / np.sqrt(i) for i, o in zip(sizes[:-1], sizes[1:])]
    return ReluNetwork(("z1", "z2", "z3", "z4", "v")[-sizes[0]:], tuple(W), tuple(b))


# --- independent references ---------------------------------------------------------------------
def exact_1d_extremes(net: ReluNetwork, lo: float, hi: float) -> tuple[float, float]:
    """Exact min and max of a 1-input network on [lo, hi]: follow the affine pieces layer by
    layer, splitting at every zero crossing, and evaluate at all breakpoints and endpoints."""
    # a piece: (t0, t1, alpha, beta) with h(t) = alpha t + beta on [t0, t1]
    pieces = [(lo, hi, np.ones(1), np.zeros(1))]
    for W, b in zip(net.weights[:-1], net.biases[:-1]):
        new = []
        for t0, t1, a, c in pieces:
            pa, pc = W @ a, W @ c + b  # pre-activations pa t + pc
            cuts = sorted({t0, t1} | {float(-pc[j] / pa[j]) for j in range(pa.size)
                                      if pa[j] != 0 and t0 < -pc[j] / pa[j] < t1})
            for s0, s1 in zip(cuts[:-1], cuts[1:]):
                mid = (s0 + s1) / 2
                on = (pa * mid + pc) > 0
                new.append((s0, s1, pa * on, pc * on))
        pieces = new
    ts = np.array(sorted({p[0] for p in pieces} | {p[1] for p in pieces}))
    ys = net.forward(ts[:, None])
    return float(ys.min()), float(ys.max())


def brute_force_extremes(net: ReluNetwork, lo: np.ndarray, hi: np.ndarray) -> tuple[float, float]:
    """Min and max over every sign vector: on the closed cell of a pattern the network is affine,
    the closed cells cover the box, so the extremes are those of one LP per pattern."""
    d = net.n_inputs
    best_min, best_max = np.inf, -np.inf
    sizes = net.hidden_sizes
    for flat in itertools.product([False, True], repeat=sum(sizes)):
        M, m = np.eye(d), np.zeros(d)
        G, g = [], []
        pos = 0
        for W, b, n in zip(net.weights[:-1], net.biases[:-1], sizes):
            on = np.array(flat[pos:pos + n])
            pos += n
            A, a = W @ M, W @ m + b
            sign = np.where(on, -1.0, 1.0)
            G.append(sign[:, None] * A)
            g.append(-sign * a)
            M, m = A * on[:, None], a * on
        c = (net.weights[-1] @ M)[0]
        c0 = float((net.weights[-1] @ m + net.biases[-1])[0])
        for s in (1.0, -1.0):
            r = linprog(s * c, A_ub=np.vstack(G), b_ub=np.concatenate(g), bounds=list(zip(lo, hi)), method="highs")
            if r.status == 0:
                v = s * r.fun + c0
                best_min, best_max = min(best_min, v), max(best_max, v)
    return best_min, best_max


def check_result(r: RangeResult, net: ReluNetwork, lo: np.ndarray, hi: np.ndarray) -> None:
    """Status before values: then every sample inside the proven range, witnesses re-evaluated."""
    assert r.status == "optimal", r.to_dict()
    y = net.forward(sample(lo, hi, 1000))
    for e, s in ((r.maximum, 1.0), (r.minimum, -1.0)):
        assert e.optimal and e.value is not None and e.bound is not None and e.point is not None
        assert e.point_value is not None
        assert np.all(e.point >= lo) and np.all(e.point <= hi)
        assert e.point_value == pytest.approx(float(net.forward(e.point)), abs=0)
        assert abs(e.point_value - e.value) <= TOL * (1 + abs(e.value))
        assert s * e.bound >= s * e.value - TOL  # the bound is on the safe side of the value
    assert r.upper is not None and r.lower is not None
    assert r.maximum.value is not None and r.minimum.value is not None
    assert r.upper + TOL >= y.max() and r.maximum.value + TOL >= y.max()
    assert r.lower - TOL <= y.min() and r.minimum.value - TOL <= y.min()


# --- properties -------------------------------------------------------------------------------------
@settings(max_examples=60)
@given(data=st.data())
def test_range_encloses_samples_and_witnesses_are_reevaluated(data: st.DataObject) -> None:
    net = data.draw(networks())
    lo, hi = data.draw(boxes(net.n_inputs))
    r = output_range(net, lo, hi)
    check_result(r, net, lo, hi)


@settings(max_examples=50)
@given(data=st.data())
def test_range_is_exact_for_one_input(data: st.DataObject) -> None:
    net = data.draw(networks(min_inputs=1, max_inputs=1))
    lo, hi = data.draw(boxes(1))
    r = output_range(net, lo, hi)
    check_result(r, net, lo, hi)
    emin, emax = exact_1d_extremes(net, float(lo[0]), float(hi[0]))
    assert r.maximum.value == pytest.approx(emax, abs=TOL)
    assert r.minimum.value == pytest.approx(emin, abs=TOL)
    dense = net.forward(np.linspace(lo[0], hi[0], 20001)[:, None])
    assert r.upper is not None and r.lower is not None
    assert dense.max() <= r.upper + TOL and dense.min() >= r.lower - TOL


@settings(max_examples=40)
@given(data=st.data())
def test_range_matches_brute_force_over_sign_vectors(data: st.DataObject) -> None:
    net = data.draw(networks(max_hidden=6, max_width=4))
    lo, hi = data.draw(boxes(net.n_inputs))
    r = output_range(net, lo, hi)
    assert r.status == "optimal"
    bmin, bmax = brute_force_extremes(net, lo, hi)
    assert r.maximum.value == pytest.approx(bmax, abs=TOL)
    assert r.minimum.value == pytest.approx(bmin, abs=TOL)


@settings(max_examples=25)
@given(data=st.data())
def test_range_matches_max_of_per_region_lps(data: st.DataObject) -> None:
    regions_mod = pytest.importorskip("verify.regions")
    enumerate_regions = getattr(regions_mod, "enumerate_regions", None)
    if enumerate_regions is None:
        pytest.skip("verify.regions.enumerate_regions not available yet")
    net = data.draw(networks(max_hidden=8))
    lo, hi = data.draw(boxes(net.n_inputs))
    regions = enumerate_regions(net, lo, hi)
    if not regions or not all(hasattr(g, "polytope") and hasattr(g, "c") and hasattr(g, "c0") for g in regions):
        pytest.skip("regions do not expose polytope / c / c0")
    vmax, vmin = -np.inf, np.inf
    for g in regions:
        for s in (1.0, -1.0):
            lp = linprog(-s * np.asarray(g.c), A_ub=np.asarray(g.polytope.A), b_ub=np.asarray(g.polytope.b),
                         bounds=list(zip(lo, hi)), method="highs")
            assert lp.status == 0
            v = -lp.fun * s + float(g.c0) if s > 0 else lp.fun + float(g.c0)
            vmax, vmin = (max(vmax, v), vmin) if s > 0 else (vmax, min(vmin, v))
    r = output_range(net, lo, hi)
    assert r.status == "optimal"
    assert r.maximum.value == pytest.approx(vmax, abs=TOL)
    assert r.minimum.value == pytest.approx(vmin, abs=TOL)


@settings(max_examples=30)
@given(data=st.data())
def test_options_do_not_change_the_extremes(data: st.DataObject) -> None:
    net = data.draw(networks())
    lo, hi = data.draw(boxes(net.n_inputs))
    ref = output_range(net, lo, hi)
    plain = output_range(net, lo, hi, tighten="interval", objective_reduction=False, incumbent_cut=False)
    assert ref.status == plain.status == "optimal"
    assert ref.maximum.value == pytest.approx(plain.maximum.value, abs=TOL)
    assert ref.minimum.value == pytest.approx(plain.minimum.value, abs=TOL)
    assert ref.n_binaries[0] <= plain.n_binaries[0] and ref.n_binaries[1] <= plain.n_binaries[1]


@settings(max_examples=25)
@given(data=st.data())
def test_interval_encloses_lp_encloses_milp_neuron_ranges(data: st.DataObject) -> None:
    net = data.draw(networks(max_depth=3))
    lo, hi = data.draw(boxes(net.n_inputs))
    ib = interval_bounds(net, lo, hi)
    lb = lp_tightened_bounds(net, lo, hi)
    P = net.pre_activations(sample(lo, hi, 500))
    for k in range(len(net.hidden_sizes)):
        for j in range(net.hidden_sizes[k]):
            rmin = neuron_extreme(net, lb, k, j, sense="min")
            rmax = neuron_extreme(net, lb, k, j, sense="max")
            assert rmin.status == rmax.status == "optimal"
            assert ib.lower[k][j] <= lb.lower[k][j] <= rmin.bound + TOL
            assert rmax.bound - TOL <= lb.upper[k][j] <= ib.upper[k][j]
            assert rmin.value - TOL <= P[k][:, j].min() and P[k][:, j].max() <= rmax.value + TOL


def test_neuron_extreme_of_the_output_and_of_a_constant() -> None:
    net = random_net([2, 4, 1], 0)
    b = lp_tightened_bounds(net, [-1, -1], [1, 1])
    r = output_range(net, [-1, -1], [1, 1], bounds=b)
    top = neuron_extreme(net, b, 1, 0, sense="max")
    assert top.status == "optimal" and top.value == pytest.approx(r.maximum.value, abs=TOL)
    dead = ReluNetwork(("z1",), (np.array([[1.0]]), np.array([[2.0]]), np.array([[1.0]])),
                       (np.array([-5.0]), np.array([0.5]), np.array([0.0])))
    bd = interval_bounds(dead, [-1], [1])
    c = neuron_extreme(dead, bd, 1, 0, sense="max")  # the only input neuron is always off
    assert c.status == "optimal" and c.value == c.bound == 0.5
    with pytest.raises(InputError, match=r"neuron: expected an integer in 0..0"):
        neuron_extreme(dead, bd, 1, 1, sense="max")
    with pytest.raises(InputError, match="sense: expected 'min' or 'max'"):
        neuron_extreme(dead, bd, 1, 0, sense="up")  # type: ignore[arg-type]


def test_best_sample_is_a_witness() -> None:
    net = random_net([3, 12, 1], 4)
    lo, hi = -np.ones(3), np.ones(3)
    x, v = best_sample(net, lo, hi, "max")
    assert np.all(x >= lo) and np.all(x <= hi) and v == float(net.forward(x))
    assert v >= net.forward(sample(lo, hi, 500)).max() - 1e-12 or v >= 0.95 * net.forward(sample(lo, hi, 500)).max()
    r = output_range(net, lo, hi)
    assert r.maximum.value >= v - TOL


# --- seeded faults --------------------------------------------------------------------------------
def test_shrunken_big_m_is_caught_by_sampling() -> None:
    """A big-M below the true bound cuts the arg max off: the MILP maximum drops below a sampled
    value. The sampled-max property above would fail on such a bug."""
    net = ReluNetwork(("z1", "v"), (np.array([[1.0, 1.0], [1.0, -1.0]]), np.array([[1.0, 0.5]])),
                      (np.array([0.0, 0.0]), np.array([0.0])))
    lo, hi = -np.ones(2), np.ones(2)
    b = lp_tightened_bounds(net, lo, hi)
    y_sampled = net.forward(sample(lo, hi, 100)).max()  # 2 at (1, 1)
    good = output_range(net, lo, hi, bounds=b)
    assert good.status == "optimal" and good.maximum.value == pytest.approx(y_sampled, abs=TOL)
    shrunk = dataclasses.replace(b, upper=(b.upper[0] * np.array([0.5, 1.0]),))
    bad, _ = network_extreme(net, shrunk, sense="max", incumbent_cut=False)
    assert bad.status == "optimal"  # the solver cannot know ...
    assert bad.value < y_sampled - 0.1  # ... but the sample proves the MILP max wrong
    with pytest.raises(AssertionError):
        check_result(output_range(net, lo, hi, bounds=shrunk, incumbent_cut=False), net, lo, hi)


def test_time_limit_is_inconclusive_with_valid_bounds() -> None:
    net = random_net([4, 32, 32, 1], 0)
    lo, hi = -np.ones(4), np.ones(4)
    r = output_range(net, lo, hi, tighten="interval", time_limit=0.1, objective_reduction=False, incumbent_cut=False)
    assert r.status == "inconclusive"
    assert "time_limit" in (r.maximum.status, r.minimum.status)
    assert not (r.maximum.optimal and r.minimum.optimal)
    y = net.forward(sample(lo, hi, 2000))
    assert r.upper is not None and r.upper >= y.max() - TOL
    assert r.lower is not None and r.lower <= y.min() + TOL
    for e in (r.maximum, r.minimum):
        if e.point is not None:  # a witness (MILP incumbent), re-evaluated
            assert e.point_value == float(net.forward(e.point))


def test_inaccurate_solver_value_is_flagged(monkeypatch: pytest.MonkeyPatch) -> None:
    real = extremes.solve_model

    def lying(model: Any, **kw: Any) -> Any:
        r = real(model, **kw)
        return dataclasses.replace(r, value=r.value + 1e-3 if r.sense == "max" else r.value)

    monkeypatch.setattr(extremes, "solve_model", lying)
    net = random_net([2, 6, 1], 1)
    r = output_range(net, [-1, -1], [1, 1])
    assert r.maximum.status == "inaccurate" and r.minimum.status == "optimal"
    assert r.status == "inaccurate"


def test_infeasible_milp_over_a_box_is_an_error_not_a_proof(monkeypatch: pytest.MonkeyPatch) -> None:
    from verify.solvers.highs import SolveResult

    monkeypatch.setattr(extremes, "solve_model", lambda model, **kw: SolveResult("infeasible", None, None, None, 0.0))
    net = random_net([2, 3, 1], 2)
    b = interval_bounds(net, [-1, -1], [1, 1])
    r = output_range(net, [-1, -1], [1, 1], bounds=b)
    assert r.status == "inconclusive" and r.maximum.status == "error"
    assert r.upper == b.output_upper and r.lower == b.output_lower


def test_range_result_round_trip() -> None:
    net = random_net([2, 5, 1], 3)
    r = output_range(net, [-1, -1], [1, 1])
    d = json.loads(json.dumps(r.to_dict()))
    assert ExtremeResult.from_dict(d["maximum"]) == r.maximum
    assert d["status"] == "optimal" and d["bounds_method"] == "lp"
    with pytest.raises(ValueError):
        r.maximum.point[0] = 0.0  # type: ignore[index]


# --- error paths -------------------------------------------------------------------------------------
def test_output_range_errors() -> None:
    net = random_net([2, 3, 1], 0)
    with pytest.raises(DimensionError, match=r"lower: expected 2 entries \(z4, v\), found shape 3"):
        output_range(net, [0, 0, 0], [1, 1])
    with pytest.raises(InputError, match=r"lower: exceeds upper at z4 \(2.0 > 1.0\)"):
        output_range(net, [2, 0], [1, 1])
    with pytest.raises(InputError, match="upper: expected finite numbers"):
        output_range(net, [0, 0], [np.nan, 1])
    with pytest.raises(InputError, match="time_limit: expected a positive number or None"):
        output_range(net, [0, 0], [1, 1], time_limit=0)
    with pytest.raises(InputError, match="tighten: expected 'lp' or 'interval'"):
        output_range(net, [0, 0], [1, 1], tighten="milp")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="point_tol: expected a finite number >= 0"):
        output_range(net, [0, 0], [1, 1], point_tol=-1.0)
    with pytest.raises(InputError, match="bounds: computed for another box"):
        output_range(net, [0, 0], [1, 1], bounds=interval_bounds(net, [-1, -1], [1, 1]))
    with pytest.raises(InputError, match="sense: expected 'min' or 'max'"):
        network_extreme(net, interval_bounds(net, [0, 0], [1, 1]), sense="maximum")  # type: ignore[arg-type]
    other: NeuronBounds = interval_bounds(random_net([2, 4, 1], 0), [0, 0], [1, 1])
    with pytest.raises(DimensionError, match="bounds: expected hidden sizes"):
        output_range(net, [0, 0], [1, 1], bounds=other)


def test_affine_network_and_point_box() -> None:
    aff = ReluNetwork(("z1", "v"), (np.array([[1.0, -2.0]]),), (np.array([0.5]),))
    r = output_range(aff, [-1, -1], [1, 1])
    assert r.status == "optimal" and r.n_binaries == (0, 0)
    assert r.maximum.value == pytest.approx(3.5, abs=TOL) and r.minimum.value == pytest.approx(-2.5, abs=TOL)
    net = ReluNetwork(("z1", "v"), (np.array([[1.0, -2.0], [1.0, 1.0]]), np.array([[1.0, -1.0]])),
                      (np.array([0.5, 0.0]), np.array([0.0])))
    x = np.array([0.3, 0.2])
    r = output_range(net, x, x)  # a degenerate box is allowed
    assert r.status == "optimal"
    assert r.maximum.value == pytest.approx(float(net.forward(x)), abs=TOL)
    assert r.minimum.value == pytest.approx(float(net.forward(x)), abs=TOL)
