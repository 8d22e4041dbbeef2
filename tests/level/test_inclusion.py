"""The second-pass counterexample search for E(P, c) in Z_K: just below the level nothing is found,
just above it a counterexample that re-evaluates (float forward pass and exact rationals) is found,
of the kind of the active piece; budgets give 'inconclusive', never 'none_found'."""

from __future__ import annotations

import itertools
import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from verify.errors import InputError
from verify.level.inclusion import (
    InclusionSearchResult,
    reevaluate_counterexample,
    search_inclusion_counterexample,
)
from verify.level import LevelProblem, level_qp, workspace_faces
from verify.network import ReluNetwork

BELOW, ABOVE = 1 - 1e-5, 1 + 1e-3


def brunovsky(n: int) -> tuple[np.ndarray, np.ndarray]:
    A = np.eye(n, k=1)
    B = np.zeros((n, 1))
    B[-1, 0] = 1.0
    return A, B


def random_problem(seed: int, *, depth: int = 1, n: int = 3, wide: bool = False) -> LevelProblem:
    """As in tests/level/test_level.py; ``wide`` takes a large workspace, so that the network binds."""
    rng = np.random.default_rng(seed)
    first = 2 if seed % 2 else 1
    inputs = tuple(f"z{i}" for i in range(first, n + 1)) + ("v",)
    d = len(inputs)
    sizes = [d] + [int(rng.integers(2, 7)) for _ in range(depth)] + [1]
    W = [rng.normal(size=(b, a)) / math.sqrt(a) for a, b in itertools.pairwise(sizes)]
    b = [rng.normal(size=s) * 0.5 for s in sizes[1:]]
    net = ReluNetwork(inputs, tuple(W), tuple(b))
    L = rng.normal(size=(n, n))
    P = L @ L.T + 0.2 * np.eye(n)
    P = (P + P.T) / 2
    K = -rng.uniform(0.2, 2.0, size=n)
    lower = -rng.uniform(0.5, 3.0, size=d) * (10 if wide else 1)
    upper = rng.uniform(0.5, 3.0, size=d) * (10 if wide else 1)
    y0 = abs(float(net.forward(np.zeros(d))))
    u_bar = y0 + float(rng.uniform(0.2, 1.5))
    A, B = brunovsky(n)
    return LevelProblem(network=net, lower=lower, upper=upper, A=A, B=B, K=K, P=P, kappa=0.01,
                        epsilon=0.0, u_bar=u_bar)


# A Quad1D-like problem: the paper's P, K = -B'P, a 3-5-1 network on (z2, z3, v) (weights of a
# trained Quad1D net rounded to 4 digits), u_bar = 0.1745 rad, epsilon = 0.0026.
QUAD_W = (
    np.array([[-0.0899, -0.2583, -0.0498], [0.0655, 0.2616, -0.0024], [-0.1142, -0.3853, -0.0751],
              [0.0775, 0.2604, 0.0513], [0.07, 0.3679, 0.1159]]),
    np.array([[-0.1546, 0.0683, -0.0654, 0.0992, 0.0683]]),
)
QUAD_B = (np.array([0.9658, 0.8083, 0.0717, -0.0844, 1.2623]), np.array([0.0136]))
QUAD_P = np.array([[0.214, 0.307, 0.394], [0.307, 0.728, 0.797], [0.394, 0.797, 1.290]])
#: the default box (the network constraint binds) and the paper's box (the face z2 = 1.5 binds)
QUAD_BOXES = {
    "network": ([-3.2, -2.3, -1.6], [3.2, 2.3, 1.6]),
    "workspace": ([-1.5, -1.1, -0.75], [1.5, 1.1, 0.75]),
}


def quad1d_problem(box: str) -> LevelProblem:
    lo, hi = QUAD_BOXES[box]
    A, B = brunovsky(3)
    net = ReluNetwork(("z2", "z3", "v"), QUAD_W, QUAD_B)
    return LevelProblem(network=net, lower=np.array(lo), upper=np.array(hi), A=A, B=B, K=-QUAD_P[2],
                        P=QUAD_P, kappa=0.01, epsilon=0.0026, u_bar=0.1745)


def assert_counterexample(pb: LevelProblem, c: float, res: InclusionSearchResult) -> None:
    """The reported point re-evaluates, independently of the module's own checks."""
    assert res.status == "refuted" and res.point is not None and res.violation is not None
    z = res.point
    assert float(z @ pb.P @ z) <= c
    assert res.value == pytest.approx(float(z @ pb.P @ z), rel=1e-12)
    x = pb.T @ z
    if res.violation.startswith("workspace:"):
        _, name, side = res.violation.split(":")
        r = pb.network.inputs.index(name)
        assert x[r] > pb.upper[r] if side == "upper" else x[r] < pb.lower[r]
    else:
        assert np.all(x <= pb.upper) and np.all(x >= pb.lower)
        y = float(pb.network.forward(x))
        assert (y if res.violation == "network+" else -y) > pb.bound
        # exact at the decimal point
        zq = [Fraction(repr(float(v))) for v in z]
        xq = [sum((Fraction(float(t)) * v for t, v in zip(row, zq)), Fraction(0)) for row in pb.T]
        yq = pb.network.forward_exact(xq)
        beta = Fraction(pb.u_bar) - Fraction(pb.epsilon)
        assert (yq if res.violation == "network+" else -yq) > beta
    assert reevaluate_counterexample(pb, c, z) is not None


def check_below_and_above(pb: LevelProblem) -> tuple[InclusionSearchResult, InclusionSearchResult]:
    lr = level_qp(pb)
    below = search_inclusion_counterexample(pb, lr.level * BELOW)
    assert below.status == "none_found", below.reason
    assert below.point is None and below.violation is None
    for info in below.stats["signs"].values():
        assert info["violation_bound"] < 0
    c = lr.level * ABOVE
    above = search_inclusion_counterexample(pb, c)
    assert_counterexample(pb, c, above)
    # the kind of the violation matches the active piece where that is unambiguous
    faces = sorted(workspace_faces(pb), key=lambda f: f[0])
    assert above.violation is not None
    if lr.active["kind"] == "workspace":
        assert above.violation.startswith("workspace:")
        if len(faces) < 2 or faces[1][0] > c:
            assert above.violation == f"workspace:{lr.active['input']}:{lr.active['side']}"
    elif not faces or faces[0][0] > c:
        assert above.violation.startswith("network")
    return below, above


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10**6), depth=st.integers(1, 2), wide=st.booleans())
def test_random_problems_below_and_above_the_level(seed: int, depth: int, wide: bool) -> None:
    check_below_and_above(random_problem(seed, depth=depth, wide=wide))


@pytest.mark.parametrize("seed", [0, 1, 26, 32])
def test_network_bound_binds(seed: int) -> None:
    # wide workspaces: the network bound sets the level, the MILP finds the violation
    pb = random_problem(seed, depth=1 + seed % 2, wide=True)
    assert level_qp(pb).active["kind"] == "network"
    below, above = check_below_and_above(pb)
    assert above.violation in ("network+", "network-")
    assert above.rounds >= 1 and below.rounds >= 2  # both signs were searched below the level
    if seed in (1, 26, 32):  # the witness is not a face contact: tangent cuts refine the polyhedron
        assert below.cuts > 0 and above.cuts > 0


@pytest.mark.parametrize("box", sorted(QUAD_BOXES))
def test_quad1d_like(box: str) -> None:
    pb = quad1d_problem(box)
    lr = level_qp(pb)
    assert lr.active["kind"] == box
    _below, above = check_below_and_above(pb)
    assert above.violation is not None
    if box == "workspace":
        assert above.violation == "workspace:z2:upper"
        assert above.rounds == 0  # closed form, no MILP
    else:
        assert above.violation == f"network{'+' if lr.active['sign'] > 0 else '-'}"
        # z1, which the network does not take, still matters through v = Kz
        assert above.point is not None and above.point[0] != 0.0
        z0 = above.point.copy()
        z0[0] = 0.0
        assert (pb.T @ z0)[2] != pytest.approx((pb.T @ above.point)[2])


def test_tiny_time_limit_is_inconclusive() -> None:
    for pb in (quad1d_problem("network"), random_problem(2, wide=True)):
        c = level_qp(pb).level * BELOW
        res = search_inclusion_counterexample(pb, c, time_limit=1e-4)
        assert res.status == "inconclusive"
        assert "time limit" in (res.reason or "")
        assert res.point is None


def test_round_budget_is_inconclusive() -> None:
    pb = quad1d_problem("network")
    c = level_qp(pb).level * BELOW
    full = search_inclusion_counterexample(pb, c)
    assert full.status == "none_found" and full.rounds >= 2
    res = search_inclusion_counterexample(pb, c, max_rounds=full.rounds - 1)
    assert res.status == "inconclusive" and "round budget" in (res.reason or "")


def test_interval_bounds_give_the_same_answers() -> None:
    pb = random_problem(9, depth=2, wide=True)
    c = level_qp(pb).level
    assert search_inclusion_counterexample(pb, c * BELOW, tighten="interval").status == "none_found"
    res = search_inclusion_counterexample(pb, c * ABOVE, tighten="interval")
    assert_counterexample(pb, c * ABOVE, res)


def test_exact_level_string_and_progress() -> None:
    pb = quad1d_problem("network")
    c = level_qp(pb).level * ABOVE
    calls: list[tuple[int, int]] = []
    res = search_inclusion_counterexample(pb, repr(c), progress=lambda i, n: calls.append((i, n)))
    assert_counterexample(pb, c, res)
    assert calls and calls[-1] == (res.rounds, 500)


def test_origin_violating_is_refuted_at_once() -> None:
    A, B = brunovsky(2)
    net = ReluNetwork(("z1", "v"), (np.array([[1.0, 0.0]]), np.array([[1.0]])), (np.array([0.0]), np.array([-0.5])))
    pb = LevelProblem(network=net, lower=np.array([-1.0, -1.0]), upper=np.array([1.0, 1.0]), A=A, B=B,
                      K=np.array([-1.0, -1.0]), P=np.eye(2), kappa=0.01, epsilon=0.0, u_bar=0.25)
    res = search_inclusion_counterexample(pb, 0.1)
    assert res.status == "refuted" and res.violation == "network-" and res.rounds == 0
    assert res.point is not None and np.all(res.point == 0.0)


def test_reevaluate_and_round_trip() -> None:
    pb = quad1d_problem("workspace")
    c = level_qp(pb).level * ABOVE
    res = search_inclusion_counterexample(pb, c)
    assert res.point is not None
    assert reevaluate_counterexample(pb, c, res.point) == res.violation
    assert reevaluate_counterexample(pb, c, 0.5 * res.point) is None  # back inside the workspace
    assert reevaluate_counterexample(pb, c, 2.0 * res.point) is None  # outside E(P, c)
    d = res.to_dict()
    back = InclusionSearchResult.from_dict(d)
    assert back.to_dict() == d
    assert back.point is not None and np.array_equal(back.point, res.point)
    with pytest.raises(ValueError):
        back.point[0] = 1.0  # read-only
    with pytest.raises(InputError, match="missing key 'rounds'"):
        InclusionSearchResult.from_dict({k: v for k, v in d.items() if k != "rounds"})
    with pytest.raises(InputError, match="status: expected one of"):
        InclusionSearchResult.from_dict({**d, "status": "verified"})


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"c": 0.0}, "c: expected a positive finite number, found 0.0"),
        ({"c": -1.0}, "c: expected a positive finite number"),
        ({"c": float("nan")}, "c: expected a positive finite number, found nan"),
        ({"c": float("inf")}, "c: expected a positive finite number, found inf"),
        ({"c": True}, "c: expected a positive finite number, found True"),
        ({"c": "abc"}, "c: expected a positive finite number, found 'abc'"),
        ({"time_limit": 0}, "time_limit: expected a positive number or None, found 0"),
        ({"max_rounds": 0}, "max_rounds: expected a positive integer, found 0"),
        ({"max_rounds": 2.5}, "max_rounds: expected a positive integer, found 2.5"),
        ({"tighten": "milp"}, "tighten: expected 'lp' or 'interval', found 'milp'"),
    ],
)
def test_bad_options(kwargs: dict, match: str) -> None:  # type: ignore[type-arg]
    pb = quad1d_problem("network")
    args = {"c": 1.0, **kwargs}
    c = args.pop("c")
    with pytest.raises(InputError, match=match):
        search_inclusion_counterexample(pb, c, **args)


def test_bad_problem_and_point() -> None:
    with pytest.raises(InputError, match="problem: expected a LevelProblem, found dict"):
        search_inclusion_counterexample({}, 1.0)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="z: expected 3 numbers"):
        reevaluate_counterexample(quad1d_problem("network"), 1.0, [0.0, 0.0])


def test_touching_a_face_is_inconclusive() -> None:
    # at the face level itself (and a hair below) the ellipsoid touches z2 = 1.5 within rounding:
    # no counterexample re-evaluates, and the search must not claim 'none_found'
    pb = quad1d_problem("workspace")
    c = level_qp(pb).level
    for f in (1.0, 1 - 1e-12):
        res = search_inclusion_counterexample(pb, c * f)
        assert res.status == "inconclusive", res
        assert "workspace:z2:upper" in (res.reason or "")


def test_touching_the_network_bound_is_inconclusive() -> None:
    pb = quad1d_problem("network")
    res = search_inclusion_counterexample(pb, level_qp(pb).level * (1 - 1e-10))
    assert res.status == "inconclusive" and "within" in (res.reason or "")
