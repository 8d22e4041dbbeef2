"""Neuron bounds: soundness (enclosure of sampled pre-activations), nesting, outward rounding,
safe LP bounds from arbitrary duals, fallbacks, serialisation and error paths."""

from __future__ import annotations

import json
import math
from fractions import Fraction
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from tests.strategies import boxes, networks
from verify.bounds import (
    NeuronBounds,
    check_box,
    interval_bounds,
    lp_tightened_bounds,
    safe_lp_bound,
)
from verify.errors import DimensionError, InputError
from verify.network import ReluNetwork

SLACK = 1e-9  # sampled values are computed in floating point too


def sample_points(lo: np.ndarray, hi: np.ndarray, n: int = 400, seed: int = 0) -> np.ndarray:
    """Corners, centre and uniform points of the box."""
    rng = np.random.default_rng(seed)
    d = lo.size
    corners = np.array([[hi[i] if (c >> i) & 1 else lo[i] for i in range(d)] for c in range(2 ** min(d, 8))])
    return np.vstack([corners, (lo + hi) / 2, rng.uniform(lo, hi, size=(n, d))])


@st.composite
def net_and_box(draw: st.DrawFn, **kw: Any) -> tuple[ReluNetwork, np.ndarray, np.ndarray]:
    net = draw(networks(**kw))
    lo, hi = draw(boxes(net.n_inputs))
    return net, lo, hi


def assert_encloses(outer: NeuronBounds, inner: NeuronBounds, slack: float = 0.0) -> None:
    for k, (ol, ou, il, iu) in enumerate(zip(outer.lower, outer.upper, inner.lower, inner.upper)):
        assert np.all(ol <= il + slack), f"layer {k} lower"
        assert np.all(iu <= ou + slack), f"layer {k} upper"
    assert outer.output_lower <= inner.output_lower + slack
    assert inner.output_upper <= outer.output_upper + slack


def assert_contains_samples(b: NeuronBounds, net: ReluNetwork, X: np.ndarray) -> None:
    for k, P in enumerate(net.pre_activations(X)):
        assert np.all(P >= b.lower[k][None, :] - SLACK), f"layer {k}: a sample below the lower bound"
        assert np.all(P <= b.upper[k][None, :] + SLACK), f"layer {k}: a sample above the upper bound"
        assert np.all(P[:, b.stable_active[k]] >= -SLACK)
        assert np.all(P[:, b.stable_inactive[k]] <= SLACK)
    y = net.forward(X)
    assert np.all(y >= b.output_lower - SLACK) and np.all(y <= b.output_upper + SLACK)


# --- interval bounds ---------------------------------------------------------------------------
def test_interval_first_layer_is_exact_range() -> None:
    net = ReluNetwork(("z1", "v"), (np.array([[1.0, -2.0], [0.5, 0.25]]), np.array([[1.0, 1.0]])),
                      (np.array([0.5, -1.0]), np.array([0.0])))
    b = interval_bounds(net, [-1.0, 0.0], [1.0, 2.0])
    # neuron 0: x - 2v + 0.5 over [-1,1]x[0,2]: [-4.5, 1.5]; neuron 1: 0.5x + 0.25v - 1: [-1.5, 0]
    assert b.lower[0] == pytest.approx([-4.5, -1.5], abs=1e-14)
    assert b.upper[0] == pytest.approx([1.5, 0.0], abs=1e-14)
    assert np.all(b.lower[0] <= [-4.5, -1.5]) and np.all(b.upper[0] >= [1.5, 0.0])  # outward
    assert b.stable_inactive[0].tolist() == [False, False]  # upper 0 rounded up: not proven < 0
    assert b.method == "interval"


@settings(max_examples=60)
@given(
    W=st.lists(st.lists(st.floats(-3, 3, allow_nan=False), min_size=3, max_size=3), min_size=1, max_size=4),
    bias=st.floats(-3, 3),
    lo=st.lists(st.floats(-2, 2), min_size=3, max_size=3),
    width=st.lists(st.floats(0, 2), min_size=3, max_size=3),
)
def test_interval_first_layer_rounds_outward_against_exact_rationals(
    W: list[list[float]], bias: float, lo: list[float], width: list[float]
) -> None:
    Wm = np.array(W)
    lo_a = np.array(lo)
    hi_a = lo_a + np.array(width)
    net = ReluNetwork(("z1", "z2", "v"), (Wm, np.ones((1, Wm.shape[0]))), (np.full(Wm.shape[0], bias), np.zeros(1)))
    b = interval_bounds(net, lo_a, hi_a)
    for j in range(Wm.shape[0]):
        exact_lo = Fraction(bias) + sum(Fraction(w) * Fraction(l if w >= 0 else h)
                                        for w, l, h in zip(Wm[j], lo_a, hi_a))
        exact_hi = Fraction(bias) + sum(Fraction(w) * Fraction(h if w >= 0 else l)
                                        for w, l, h in zip(Wm[j], lo_a, hi_a))
        assert Fraction(b.lower[0][j]) <= exact_lo
        assert Fraction(b.upper[0][j]) >= exact_hi
        scale = 1.0 + abs(bias) + float(np.abs(Wm[j]) @ np.maximum(np.abs(lo_a), np.abs(hi_a)))
        assert float(exact_lo) - b.lower[0][j] <= 1e-13 * scale  # ... and by only a few ulps
        assert b.upper[0][j] - float(exact_hi) <= 1e-13 * scale


@settings(max_examples=60)
@given(net_and_box())
def test_interval_and_lp_bounds_enclose_samples_and_nest(case: tuple[ReluNetwork, np.ndarray, np.ndarray]) -> None:
    net, lo, hi = case
    X = sample_points(lo, hi)
    ib = interval_bounds(net, lo, hi)
    lb = lp_tightened_bounds(net, lo, hi)
    sb = lp_tightened_bounds(net, lo, hi, split_budget=12)
    assert lb.method == "lp"
    assert_encloses(ib, lb)
    assert_encloses(ib, sb)
    # Split bounds are usually at least as tight as the plain LP, but not always: each is derived
    # from that run's LP duals, and a tighter earlier layer can change which dual HiGHS returns
    # (see test_split_bounds_need_not_nest). Both are valid, which is what matters.
    for b in (ib, lb, sb):
        assert_contains_samples(b, net, X)


def test_split_bounds_need_not_nest() -> None:
    """Shrunk hypothesis example: the split-LP lower bound of a third-layer neuron (-0.5078) is
    looser than the plain LP's (-0.4922, the true minimum); both enclose the exact range."""
    W = (np.array([[0, 0, 0], [0, 0, 0], [0, -0.75, 0.5], [1, 0, 0.25], [0, 0, 0.25]], float),
         np.array([[0, 0, 0, 0, 0], [0, 0, -0.5, 1.5, 0], [0, 0, 0, 0, 0.25]], float),
         np.array([[0, 0, 0], [0, 0, 0], [0, 0, 0], [0, -0.75, 0.25]], float), np.array([[0, 0, 0, 0]], float))
    b = (np.array([0, 0, 0, 1.5, 0.0]), np.zeros(3), np.array([0, 0, 0, 0.5]), np.zeros(1))
    net = ReluNetwork(("z3", "z4", "v"), W, b)
    lo, hi = np.array([-1.0, 0, 0]), np.array([-0.75, 0.25, 1.0])
    grid = np.stack(np.meshgrid(*[np.linspace(a, c, 41) for a, c in zip(lo, hi)]), -1).reshape(-1, 3)
    true_min = net.pre_activations(grid)[2][:, 3].min()
    assert true_min == pytest.approx(-0.4921875)
    for bounds in (lp_tightened_bounds(net, lo, hi), lp_tightened_bounds(net, lo, hi, split_budget=12)):
        assert bounds.lower[2][3] <= true_min
        assert_contains_samples(bounds, net, grid)


def test_lp_tightening_improves_a_two_layer_net() -> None:
    rng = np.random.default_rng(3)
    net = ReluNetwork(("z1", "z2", "v"), (rng.normal(size=(8, 3)), rng.normal(size=(6, 8)), rng.normal(size=(1, 6))),
                      (rng.normal(size=8), rng.normal(size=6), rng.normal(size=1)))
    lo, hi = -np.ones(3), np.ones(3)
    ib, lb = interval_bounds(net, lo, hi), lp_tightened_bounds(net, lo, hi)
    np.testing.assert_array_equal(ib.lower[0], lb.lower[0])  # the first layer is exact already
    assert lb.widths()[8:].sum() < 0.9 * ib.widths()[8:].sum()
    sb = lp_tightened_bounds(net, lo, hi, split_budget=16)
    assert sb.widths()[8:].sum() < lb.widths()[8:].sum()
    assert_contains_samples(sb, net, sample_points(lo, hi, 4000))


def test_milp_tightening_is_enclosed_and_sound() -> None:
    rng = np.random.default_rng(5)
    net = ReluNetwork(("z1", "v"), (rng.normal(size=(6, 2)), rng.normal(size=(4, 6)), rng.normal(size=(1, 4))),
                      (rng.normal(size=6), rng.normal(size=4), rng.normal(size=1)))
    lo, hi = -np.ones(2), np.ones(2)
    lb = lp_tightened_bounds(net, lo, hi)
    from verify.encoding.extremes import milp_tightened_bounds

    mb = milp_tightened_bounds(net, lb, time_limit=10.0)
    assert mb.method == "milp"
    assert_encloses(lb, mb)
    X = sample_points(lo, hi, 20000)
    assert_contains_samples(mb, net, X)
    # with a full MILP solve, the bounds are the exact ranges up to the padding
    P = net.pre_activations(X)[1]
    unst = lb.unstable[1]
    assert np.all(mb.upper[1][unst] - P.max(axis=0)[unst] <= 0.05 * (lb.upper[1] - lb.lower[1])[unst])


def test_progress_callback_counts_targets() -> None:
    rng = np.random.default_rng(0)
    net = ReluNetwork(("z1", "v"), (rng.normal(size=(3, 2)), rng.normal(size=(2, 3)), rng.normal(size=(1, 2))),
                      (rng.normal(size=3), rng.normal(size=2), rng.normal(size=1)))
    calls: list[tuple[int, int]] = []
    lp_tightened_bounds(net, [-1, -1], [1, 1], progress=lambda d, t: calls.append((d, t)))
    assert calls == [(1, 3), (2, 3), (3, 3)]


# --- safe LP bounds ----------------------------------------------------------------------------
@settings(max_examples=60)
@given(
    data=st.data(),
    m=st.integers(1, 4),
    n=st.integers(1, 4),
)
def test_safe_lp_bound_is_valid_for_any_duals(data: st.DataObject, m: int, n: int) -> None:
    q = st.integers(-8, 8).map(lambda k: k / 4)
    A = np.array(data.draw(st.lists(st.lists(q, min_size=n, max_size=n), min_size=m, max_size=m)))
    c = np.array(data.draw(st.lists(q, min_size=n, max_size=n)))
    xl = np.array(data.draw(st.lists(q, min_size=n, max_size=n)))
    xu = xl + np.array(data.draw(st.lists(st.integers(0, 8).map(lambda k: k / 4), min_size=n, max_size=n)))
    # rows feasible by construction at the box centre: r_l <= A x0 <= r_u
    x0 = (xl + xu) / 2
    ax = A @ x0
    rl = ax - np.array(data.draw(st.lists(st.sampled_from([0.0, 0.5, np.inf]), min_size=m, max_size=m)))
    ru = ax + np.array(data.draw(st.lists(st.sampled_from([0.0, 0.5, np.inf]), min_size=m, max_size=m)))
    y = np.array(data.draw(st.lists(st.floats(-5, 5), min_size=m, max_size=m)))
    A_ub = np.vstack([A[np.isfinite(ru)], -A[np.isfinite(rl)]])
    b_ub = np.concatenate([ru[np.isfinite(ru)], -rl[np.isfinite(rl)]])
    res = linprog(c, A_ub=A_ub if A_ub.size else None, b_ub=b_ub if b_ub.size else None,
                  bounds=list(zip(xl, xu)), method="highs")
    assert res.status == 0
    bound = safe_lp_bound(c, A, rl, ru, xl, xu, y, offset=0.25)
    assert bound <= res.fun + 0.25 + 1e-9


def test_safe_lp_bound_with_optimal_duals_is_tight() -> None:
    from verify.solvers.lp import HighsLP

    rng = np.random.default_rng(1)
    A = rng.normal(size=(6, 4))
    rl, ru = np.full(6, -np.inf), rng.uniform(0.5, 2, size=6)
    xl, xu = -np.ones(4), np.ones(4)
    lp = HighsLP(A, rl, ru, xl, xu)
    for _ in range(5):
        c = rng.normal(size=4)
        for sense in ("min", "max"):
            res = lp.solve(c, sense=sense)
            assert res.status == "optimal" and res.row_dual is not None and res.value is not None
            cc = c if sense == "min" else -c
            bnd = safe_lp_bound(cc, A, rl, ru, xl, xu, res.row_dual)
            v = res.value if sense == "min" else -res.value
            assert bnd <= v + 1e-12
            assert v - bnd <= 1e-8


def test_safe_lp_bound_needs_finite_column_bounds() -> None:
    assert safe_lp_bound(np.array([1.0]), np.zeros((0, 1)), np.zeros(0), np.zeros(0),
                         np.array([-np.inf]), np.array([1.0]), np.zeros(0)) == -math.inf


def test_infeasibility_is_trusted_only_with_a_checked_farkas_ray() -> None:
    from verify.bounds.lp import bigm_relaxation, infeasible_proven
    from verify.solvers.lp import HighsLP

    net = _two_layer()
    b = interval_bounds(net, [-1, -1], [1, 1])
    rel = bigm_relaxation(net, b, 1)
    lp = HighsLP(rel.A, rel.row_lower, rel.row_upper, rel.col_lower, rel.col_upper)
    # force an unstable neuron active (delta = 1) with its pre-activation <= l/2 < 0: infeasible
    i = 0
    cl, cu = rel.col_lower.copy(), rel.col_upper.copy()
    cl[rel.delta_cols[i]] = 1.0
    cu[rel.zhat_of_z[i]] = cl[rel.zhat_of_z[i]] / 2
    res = lp.solve(np.zeros(rel.A.shape[1]), col_lower=cl, col_upper=cu)
    assert res.status == "infeasible"
    assert infeasible_proven(rel, cl, cu, res.farkas)
    assert not infeasible_proven(rel, cl, cu, None)
    assert not infeasible_proven(rel, cl, cu, np.random.default_rng(0).normal(size=rel.row_lower.size) * 1e-3)
    # the same ray proves nothing about the unrestricted (feasible) LP
    assert not infeasible_proven(rel, rel.col_lower, rel.col_upper, res.farkas)


# --- fallbacks: an LP that fails or lies never yields an unsound bound ------------------------
class _FakeLP:
    def __init__(self, status: str, dual_scale: float | None) -> None:
        self.status, self.dual_scale = status, dual_scale

    def __call__(self, A: Any, rl: Any, ru: Any, cl: Any, cu: Any, **kw: Any) -> _FakeLP:
        self.m = A.shape[0]
        self.rng = np.random.default_rng(0)
        return self

    def solve(self, cost: np.ndarray, **kw: Any) -> Any:
        class R:
            pass

        r = R()
        r.status = self.status  # type: ignore[attr-defined]
        r.value = 0.0  # type: ignore[attr-defined]
        r.x = None  # type: ignore[attr-defined]
        r.row_dual = None if self.dual_scale is None else self.rng.normal(size=self.m) * self.dual_scale  # type: ignore[attr-defined]
        return r


def _two_layer() -> ReluNetwork:
    rng = np.random.default_rng(2)
    return ReluNetwork(("z1", "v"), (rng.normal(size=(5, 2)), rng.normal(size=(4, 5)), rng.normal(size=(1, 4))),
                       (rng.normal(size=5), rng.normal(size=4), rng.normal(size=1)))


@pytest.mark.parametrize("status", ["time_limit", "error", "infeasible", "node_limit"])
def test_non_optimal_lp_keeps_the_previous_bound(status: str) -> None:
    net = _two_layer()
    ib = interval_bounds(net, [-1, -1], [1, 1])
    lb = lp_tightened_bounds(net, [-1, -1], [1, 1], lp_factory=_FakeLP(status, 1.0))
    for a, b in zip(ib.lower + ib.upper, lb.lower + lb.upper):
        np.testing.assert_array_equal(a, b)
    assert (lb.output_lower, lb.output_upper) == (ib.output_lower, ib.output_upper)


def test_garbage_duals_give_loose_but_valid_bounds() -> None:
    net = _two_layer()
    lb = lp_tightened_bounds(net, [-1, -1], [1, 1], lp_factory=_FakeLP("optimal", 3.0))
    assert_encloses(interval_bounds(net, [-1, -1], [1, 1]), lb)
    assert_contains_samples(lb, net, sample_points(np.array([-1.0, -1.0]), np.ones(2), 5000))


# --- the dataclass ---------------------------------------------------------------------------
def test_neuron_bounds_read_only_and_round_trip() -> None:
    net = _two_layer()
    b = lp_tightened_bounds(net, [-1, -0.5], [1, 0.5])
    with pytest.raises(ValueError):
        b.lower[0][0] = 0.0
    with pytest.raises(ValueError):
        b.stable_active[0][0] = True
    again = NeuronBounds.from_dict(json.loads(json.dumps(b.to_dict())))
    assert again == b and again != interval_bounds(net, [-1, -0.5], [1, 0.5])
    assert again.to_dict() == b.to_dict()
    assert b.n_unstable == sum(int(u.sum()) for u in b.unstable)


def test_neuron_bounds_validation() -> None:
    ok: dict[str, Any] = {"input_lower": [0.0], "input_upper": [1.0], "lower": ([-1.0],), "upper": ([1.0],),
                          "output_lower": -1, "output_upper": 1}
    NeuronBounds(**ok)  # type: ignore[arg-type]
    with pytest.raises(InputError, match=r"lower\[0\]: exceeds upper\[0\]"):
        NeuronBounds(**{**ok, "lower": ([2.0],)})  # type: ignore[arg-type]
    with pytest.raises(InputError, match=r"lower\[0\]: bounds must be finite"):
        NeuronBounds(**{**ok, "upper": ([np.inf],)})  # type: ignore[arg-type]
    with pytest.raises(DimensionError, match="lower: expected as many layers"):
        NeuronBounds(**{**ok, "lower": ([-1.0], [-1.0])})  # type: ignore[arg-type]
    with pytest.raises(InputError, match="output_lower: exceeds output_upper"):
        NeuronBounds(**{**ok, "output_lower": 2.0})  # type: ignore[arg-type]
    with pytest.raises(InputError, match="method"):
        NeuronBounds(**{**ok, "method": "guess"})  # type: ignore[arg-type]
    with pytest.raises(InputError, match="bounds: missing key 'lower'"):
        NeuronBounds.from_dict({"input_lower": [0], "input_upper": [1]})
    with pytest.raises(DimensionError, match="bounds: expected 2 inputs, found 1"):
        NeuronBounds(**ok).check_network(_two_layer())  # type: ignore[arg-type]
    two = {**ok, "input_lower": [0.0, 0.0], "input_upper": [1.0, 1.0]}
    with pytest.raises(DimensionError, match=r"bounds: expected hidden sizes \(5, 4\), found \(1,\)"):
        NeuronBounds(**two).check_network(_two_layer())  # type: ignore[arg-type]


# --- error paths ------------------------------------------------------------------------------
@pytest.mark.parametrize("fn", [interval_bounds, lp_tightened_bounds, check_box])
def test_box_errors(fn: Any) -> None:
    net = _two_layer()
    with pytest.raises(DimensionError, match=r"lower: expected 2 entries \(z1, v\), found shape 3"):
        fn(net, [0, 0, 0], [1, 1])
    with pytest.raises(DimensionError, match="upper: expected 2 entries"):
        fn(net, [0, 0], 1.0)
    with pytest.raises(InputError, match=r"lower: exceeds upper at v \(2.0 > 1.0\)"):
        fn(net, [0, 2], [1, 1])
    with pytest.raises(InputError, match="upper: expected finite numbers"):
        fn(net, [0, 0], [1, float("nan")])
    with pytest.raises(InputError, match="lower: expected finite numbers"):
        fn(net, [-np.inf, 0], [1, 1])
    with pytest.raises(InputError, match="lower: expected 2 numbers"):
        fn(net, ["a", object()], [1, 1])


def test_option_errors() -> None:
    net = _two_layer()
    box = ([-1, -1], [1, 1])
    with pytest.raises(InputError, match="pad: expected a finite number >= 0"):
        lp_tightened_bounds(net, *box, pad=-1e-7)
    with pytest.raises(InputError, match="split_budget: expected a positive integer"):
        lp_tightened_bounds(net, *box, split_budget=0)
    from verify.encoding.extremes import milp_tightened_bounds

    with pytest.raises(InputError, match="node_limit: expected a positive integer"):
        milp_tightened_bounds(net, interval_bounds(net, *box), node_limit=2.5)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="time_limit: expected a positive number"):
        milp_tightened_bounds(net, interval_bounds(net, *box), time_limit=0)
    with pytest.raises(InputError, match="lp_time_limit: expected a positive number"):
        lp_tightened_bounds(net, *box, lp_time_limit=0)
    with pytest.raises(InputError, match="stable_tol"):
        interval_bounds(net, *box, stable_tol=float("nan"))
    with pytest.raises(InputError, match="initial: bounds were computed for another box"):
        lp_tightened_bounds(net, *box, initial=interval_bounds(net, [0, 0], [1, 1]))
    with pytest.raises(InputError, match="initial: expected NeuronBounds"):
        lp_tightened_bounds(net, *box, initial={"lower": []})  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        lp_tightened_bounds(net, *box, splitbudget=3)  # type: ignore[call-arg]
