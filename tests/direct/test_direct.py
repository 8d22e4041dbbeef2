"""The direct baseline: rigorous branch and bound on phi_u itself (no network), and ray casting.

Quad1D with the paper's gain: certified level <= ray-cast limit <= refuted level; the
counterexample re-evaluates independently (numpy, arb at high precision, exact z'Pz); the tree
replays and a perturbed one is rejected; a level 10 % above the ray-cast limit is refuted."""

from __future__ import annotations

import json
import math
from fractions import Fraction

import numpy as np
import pytest
from flint import ctx

from verify.direct import (
    LEAF_KINDS,
    DirectResult,
    RayCastResult,
    certify_direct,
    direct_level,
    ray_cast_limit,
    replay_direct_tree,
)
from verify.errors import InputError, Verdict
from verify.gains import Gain, load_gain
from verify.model import FlatModel, Interval, eval_interval, load_model
from verify.model.spec import FLAT_INPUT

#: The issue text: the exact-constraint limit for the paper's P is "about 1.760".
ISSUE_LIMIT = 1.760


@pytest.fixture(scope="module")
def quad() -> tuple[FlatModel, Gain]:
    model = load_model("quad1d")
    assert model.folder is not None
    return model, load_gain(model.folder, "paper_clf", model.A, model.B)


@pytest.fixture(scope="module")
def ray(quad: tuple[FlatModel, Gain]) -> RayCastResult:
    return ray_cast_limit(*quad)


@pytest.fixture(scope="module")
def result(quad: tuple[FlatModel, Gain], ray: RayCastResult) -> DirectResult:
    return direct_level(*quad, rel_tol=1e-2, ray=ray)


def q_exact(gain: Gain, z: np.ndarray) -> Fraction:
    zq = [Fraction(float(x)) for x in z]
    P = gain.P_exact
    return sum((zq[i] * P[i][j] * zq[j] for i in range(len(zq)) for j in range(len(zq))), Fraction(0))


def phi_enclosure(model: FlatModel, gain: Gain, z: np.ndarray, prec: int = 300) -> Interval:
    """phi_u(z, Kz) at a point, at ``prec`` bits, with v = Kz from the exact K."""
    with ctx.workprec(prec):
        env = {name: Interval.point(float(x)) for name, x in zip(model.flat_names, z)}
        v = sum((Fraction(k) * Fraction(float(x)) for k, x in zip(gain.K_exact, z)), Fraction(0))
        env[FLAT_INPUT] = Interval.point(v)
        return eval_interval(model.phi_u_expr, env)


# ------------------------------------------------------------------------------------------------
def test_ray_cast_matches_issue(ray: RayCastResult, quad: tuple[FlatModel, Gain]) -> None:
    model, gain = quad
    assert ray.crossings > 0 and ray.refined
    assert ray.limit <= ray.sampled_limit
    assert ray.limit == pytest.approx(ISSUE_LIMIT, abs=2e-3)
    # the ray point is (to float accuracy) on the boundary: z'Pz = limit, |phi_u| = u_bar
    z = ray.point
    assert float(z @ gain.P @ z) == pytest.approx(ray.limit, rel=1e-12)
    u = float(model.phi_u(z, z @ gain.K))
    assert abs(u) == pytest.approx(model.u_bar, rel=1e-9)
    # every sampled point strictly inside the limit is admissible
    rng = np.random.default_rng(1)
    S = rng.normal(size=(5000, 3))
    S /= np.linalg.norm(S, axis=1)[:, None]
    L = np.linalg.cholesky(gain.P)
    Z = np.linalg.solve(L.T, (S * math.sqrt(ray.limit * 0.999)).T).T
    assert np.all(np.abs(model.phi_u(Z, Z @ gain.K)) <= model.u_bar)


def test_levels_are_ordered(result: DirectResult, ray: RayCastResult) -> None:
    assert result.converged and result.rel_gap <= 1e-2
    assert 0 < result.certified_level <= ray.limit
    # the refuted level is the ray point pushed outward (or a lower counterexample found by the
    # search, which can only beat the ray estimate by its residual, about 1e-10)
    assert ray.limit <= result.refuted_level * (1 + 1e-9)
    assert result.certified_level < result.refuted_level


def test_certified_level_within_one_percent(result: DirectResult) -> None:
    assert result.ratio >= 0.99
    assert result.leaves == len(result.leaf_kinds) > 0
    assert set(result.leaf_kinds) == set(LEAF_KINDS)
    assert result.tree.count(-1) == result.leaves
    assert len(result.tree) == 2 * result.leaves - 1  # a complete binary tree


@pytest.mark.slow  # 15 s; the shipped proofs/quad1d_direct.json (rel_tol 1e-3) is checked in the default suite
def test_reaches_one_permille(quad: tuple[FlatModel, Gain], ray: RayCastResult) -> None:
    """What the rigorous search reaches in a test's time: 0.999 of the ray-cast limit (about 20000
    boxes; bench/bench_direct.py measures 1e-4 too)."""
    res = direct_level(*quad, rel_tol=1e-3, ray=ray)
    assert res.converged and res.ratio >= 0.999 * (1 - 1e-12)
    assert res.certified_level <= ray.limit <= res.refuted_level * (1 + 1e-9)


def test_counterexample_reevaluates(result: DirectResult, quad: tuple[FlatModel, Gain]) -> None:
    model, gain = quad
    cx = result.counterexample
    assert cx.kind == "violation"
    assert q_exact(gain, cx.z) <= Fraction(result.refuted_level)
    u = phi_enclosure(model, gain, cx.z)
    ub = Fraction(model.u_bar_exact)
    assert u.lo > Interval.point(ub).hi or u.hi < -Interval.point(ub).hi
    assert abs(float(model.phi_u(cx.z, cx.z @ gain.K))) > model.u_bar
    assert cx.u_lower <= float(u.lo) and float(u.hi) <= cx.u_upper


def test_tree_replays(result: DirectResult, quad: tuple[FlatModel, Gain]) -> None:
    model, gain = quad
    leaves = replay_direct_tree(model, gain, result.certified_level, result.root_lower, result.root_upper,
                               result.tree, result.leaf_kinds)
    assert leaves == result.leaves


def test_perturbed_tree_rejected(result: DirectResult, quad: tuple[FlatModel, Gain]) -> None:
    model, gain = quad
    args = (result.root_lower, result.root_upper)
    with pytest.raises(InputError, match="ends before"):
        replay_direct_tree(model, gain, result.certified_level, *args, result.tree[:-1], result.leaf_kinds)
    with pytest.raises(InputError, match="more kinds than leaves"):
        replay_direct_tree(model, gain, result.certified_level, *args, result.tree, result.leaf_kinds + ("inside",))
    with pytest.raises(InputError, match="expected one of"):
        replay_direct_tree(model, gain, result.certified_level, *args, result.tree,
                          ("bogus",) + result.leaf_kinds[1:])
    with pytest.raises(InputError, match="split dimension"):
        replay_direct_tree(model, gain, result.certified_level, *args, (7,) + result.tree[1:], result.leaf_kinds)
    # the same tree at the refuted level must fail (a counterexample lies in E(P, refuted))
    with pytest.raises(InputError, match="leaf|root"):
        replay_direct_tree(model, gain, result.refuted_level, *args, result.tree, result.leaf_kinds)
    # every 'outside' leaf flipped to 'inside' is caught somewhere
    flipped = tuple("inside" if k == "outside" else k for k in result.leaf_kinds)
    with pytest.raises(InputError, match="'inside' box"):
        replay_direct_tree(model, gain, result.certified_level, *args, result.tree, flipped)


def test_seeded_fault_level_above_limit_is_refuted(quad: tuple[FlatModel, Gain], ray: RayCastResult) -> None:
    model, gain = quad
    c = 1.1 * ray.limit
    for probes in (4096, 0):  # boundary probes, and the branch and bound's own probes alone
        chk = certify_direct(model, gain, c, probes=probes)
        assert not chk.certified
        assert chk.verdict is Verdict.REFUTED
        cx = chk.counterexample
        assert cx is not None
        assert q_exact(gain, cx.z) <= Fraction(c)
        assert abs(float(model.phi_u(cx.z, cx.z @ gain.K))) > model.u_bar
        assert chk.tree == ()


def test_fixed_level_below_limit_verified(quad: tuple[FlatModel, Gain], ray: RayCastResult) -> None:
    model, gain = quad
    c = 0.97 * ray.limit
    chk = certify_direct(model, gain, c)
    assert chk.verdict is Verdict.VERIFIED and chk.certified
    assert replay_direct_tree(model, gain, c, chk.root_lower, chk.root_upper, chk.tree, chk.leaf_kinds) == len(chk.leaf_kinds)
    json.dumps(chk.to_dict())


def test_budget_is_inconclusive(quad: tuple[FlatModel, Gain], ray: RayCastResult) -> None:
    chk = certify_direct(*quad, 0.97 * ray.limit, max_boxes=5)
    assert chk.verdict is Verdict.INCONCLUSIVE and "budget" in chk.reason


def test_bisection_agrees(quad: tuple[FlatModel, Gain], ray: RayCastResult, result: DirectResult) -> None:
    res = direct_level(*quad, rel_tol=0.05, ray=ray, method="bisection")
    assert res.method == "bisection"
    assert res.certified_level <= result.refuted_level
    assert res.converged and res.certified_level >= (1 - 0.05) * res.refuted_level
    model, gain = quad
    replay_direct_tree(model, gain, res.certified_level, res.root_lower, res.root_upper, res.tree, res.leaf_kinds)


def test_to_dict_is_json(result: DirectResult) -> None:
    d = json.loads(json.dumps(result.to_dict()))
    assert Fraction(d["certified_level"]) == Fraction(result.certified_level)  # exact decimal
    assert [Fraction(x) for x in d["root"]["lower"]] == [Fraction(float(x)) for x in result.root_lower]
    assert d["leaves"] == result.leaves and d["tree"] == list(result.tree)


def test_option_errors(quad: tuple[FlatModel, Gain]) -> None:
    with pytest.raises(InputError, match="rel_tol"):
        direct_level(*quad, rel_tol=0.0)
    with pytest.raises(InputError, match="method"):
        direct_level(*quad, method="simplex")
    with pytest.raises(InputError, match="level"):
        certify_direct(*quad, -1.0)
    with pytest.raises(InputError, match="directions"):
        ray_cast_limit(*quad, directions=0)
    with pytest.raises(InputError, match="root"):
        replay_direct_tree(*quad, 100.0, [-1, -1, -1], [1, 1, 1], [-1], ["inside"])


def test_tiny_budget_certifies_nothing_but_stays_sound(quad: tuple[FlatModel, Gain], ray: RayCastResult) -> None:
    res = direct_level(*quad, rel_tol=1e-2, ray=ray, max_boxes=3)
    assert not res.converged
    assert res.certified_level < ray.limit <= res.refuted_level * (1 + 1e-9)
    if res.certified_level > 0:
        model, gain = quad
        replay_direct_tree(model, gain, res.certified_level, res.root_lower, res.root_upper, res.tree, res.leaf_kinds)
    else:
        assert res.tree == () and res.leaf_kinds == ()
