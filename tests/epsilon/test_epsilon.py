"""Error bound: the certified epsilon against dense samples and the trusted kernel (which must accept
the tree and reject seeded faults), witnesses that re-evaluate, the MILP counterexample search
(refuted / verified / inconclusive), the grid baseline, domain errors and round trips."""

from __future__ import annotations

import json
import shutil
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.strategies import networks
from verify.certify.certificate import FORMAT, NETWORK_CLAIM_KEYS, SYSTEM_INFORMATIONAL
from verify.check import kernel
from verify.epsilon import (
    EpsilonResult,
    ErrorSearchResult,
    certify_epsilon,
    grid_estimate,
    leaf_bound,
    point_error,
    search_error_counterexample,
)
from verify.epsilon.enclosure import BoxEvaluator
from verify.epsilon.numbers import arb_exact, round_decimal
from verify.epsilon.search import AffineEstimator, tilted_network
from verify.errors import DimensionError, DomainError, InputError, Verdict
from verify.model import load_model
from verify.network import ReluNetwork, load_network
from verify.numeric.exact import exact_str
from verify.numeric.tolerances import EPSILON_MARGIN

ROOT = Path(__file__).resolve().parents[2]
QUAD = ROOT / "models" / "quad1d"


# ------------------------------------------------------------------------------------------------
# fixtures
# ------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def result(quad: tuple[Any, ReluNetwork]) -> EpsilonResult:
    """The default certification (target ratio 1.01)."""
    model, net = quad
    return certify_epsilon(model, net)


@pytest.fixture(scope="module")
def coarse(quad: tuple[Any, ReluNetwork]) -> EpsilonResult:
    """A coarser certification (fewer leaves) for the seeded-fault checks of first-order leaves."""
    model, net = quad
    return certify_epsilon(model, net, target_ratio=1.5, rule="first")


def claim_system(model: Any) -> dict[str, Any]:
    """``model.to_dict()`` without the informational keys (format 2 keeps those in ``summary``)."""
    return {k: v for k, v in model.to_dict().items() if k not in SYSTEM_INFORMATIONAL}


def certificate(model: Any, net: ReluNetwork, res: EpsilonResult, **override: Any) -> dict[str, Any]:
    """The minimal certificate the kernel's epsilon link reads, through a JSON round trip (numbers
    are then the decimals written). Gain entries are placeholders: that link is not checked here."""
    n = model.n
    d: dict[str, Any] = {
        "format": FORMAT,
        "model": model.name,
        "level_upper": None,
        "network": {k: v for k, v in net.to_dict().items() if k in NETWORK_CLAIM_KEYS},
        "A": [[1 if j == i + 1 else 0 for j in range(n)] for i in range(n)],
        "B": [[1 if i == n - 1 else 0] for i in range(n)],
        "K": ["-1"] * n,
        "P": [["1" if i == j else "0" for j in range(n)] for i in range(n)],
        "kappa": "1",
        "level": "1",
        "workspace": {"lower": list(res.box_lower), "upper": list(res.box_upper)},
        "u_bar": model.to_dict()["u_bar"],
        "u_scale": model.to_dict()["u_scale"],
        "epsilon": res.epsilon,
        "epsilon_lower": res.epsilon_lower(),
        "system": claim_system(model),
        "status": "verified",
        "proof": {"epsilon_tree": list(res.tree)},
    }
    d.update(override)
    if d["system"] is not None:  # the system's workspace is the certificate's, written twice
        d["system"] = dict(d["system"], workspace={k: [a, b] for k, a, b in zip(
            net.inputs, d["workspace"]["lower"], d["workspace"]["upper"])})
    return kernel.load_exact(json.dumps(d))


def check(cert: dict[str, Any]) -> int:
    c = kernel.Certificate(cert)
    n = c.check_epsilon()
    c.check_witnesses()
    return n


def preorder_subtree_end(tree: list[int], start: int) -> int:
    """Index one past the subtree rooted at ``tree[start]``."""
    need, i = 1, start
    while need:
        need += 1 if isinstance(tree[i], int) and tree[i] >= 0 else -1
        i += 1
    return i


# ------------------------------------------------------------------------------------------------
# certified epsilon
# ------------------------------------------------------------------------------------------------
def test_result_status_and_ratio(result: EpsilonResult) -> None:
    assert result.status == "target_met"
    assert result.ratio <= 1.01
    assert Fraction(result.epsilon) >= Fraction(result.lower)
    assert result.epsilon_float == float(Fraction(result.epsilon))
    assert result.leaves == sum(1 for t in result.tree if isinstance(t, dict) or t == -1)
    assert len(result.tree) == 2 * result.leaves - 1  # a full binary tree
    assert result.worst_bound <= result.epsilon_float


def test_epsilon_bounds_dense_sample(quad: tuple[Any, ReluNetwork], result: EpsilonResult) -> None:
    model, net = quad
    lo, hi = model.workspace
    rng = np.random.default_rng(7)
    X = np.vstack([rng.uniform(lo, hi, size=(300_000, 3)),
                   np.array(np.meshgrid(*[np.linspace(a, b, 41) for a, b in zip(lo, hi)])).reshape(3, -1).T])
    err = np.abs(model.target(X) - net.forward(X))
    assert err.max() <= result.epsilon_float
    # the sampled max is close to the witness (the witness is a true lower bound)
    assert err.max() <= result.lower * (1 + 1e-9) + 1e-15
    assert err.max() >= 0.95 * result.lower


def test_witness_reevaluates(quad: tuple[Any, ReluNetwork], result: EpsilonResult) -> None:
    model, net = quad
    err, xq = point_error(model, net, list(result.witness))
    assert err >= Fraction(result.lower)
    assert err <= Fraction(result.epsilon)
    lo, hi = model.workspace_exact
    assert all(a <= v <= b for v, a, b in zip(xq, lo, hi))
    # the JSON decimals of the witness are the exact point evaluated
    assert [Fraction(repr(v)) for v in result.witness] == list(xq)


def test_kernel_accepts_tree(quad: tuple[Any, ReluNetwork], result: EpsilonResult) -> None:
    model, net = quad
    assert check(certificate(model, net, result)) == result.leaves


def test_worst_leaf_bound_is_rigorous_and_tight(quad: tuple[Any, ReluNetwork], result: EpsilonResult) -> None:
    model, net = quad
    b = leaf_bound(model, net, list(map(Fraction, map(repr, result.worst_lower))), list(map(Fraction, map(repr, result.worst_upper))))
    assert b <= result.epsilon_float
    assert b >= result.lower


def test_leaf_bound_never_below_kernel(quad: tuple[Any, ReluNetwork]) -> None:
    """Our rigorous leaf enclosure, plus the published margin, dominates the kernel's own."""
    model, net = quad
    c = kernel.Certificate(certificate(model, net, EpsilonResult.from_dict(_dummy_result())))
    ev = BoxEvaluator(model, net)
    rng = np.random.default_rng(3)
    lo0, hi0 = model.workspace
    for _ in range(25):
        centre = rng.uniform(lo0, hi0)
        half = rng.uniform(1e-3, 0.6, size=3) * (hi0 - lo0) / 2
        lo = [Fraction(float(v)) for v in np.maximum(centre - half, lo0)]
        hi = [Fraction(float(v)) for v in np.minimum(centre + half, hi0)]
        mid = [(a + b) / 2 for a, b in zip(lo, hi)]
        vm, _ = c.target([(m, m) for m in mid], False)
        ub = abs(vm - kernel.exact(c.net.forward(mid)))
        _, gphi = c.target(list(zip(lo, hi)), True)
        gn = c.net.clarke(lo, hi)
        for i in range(3):
            ub += abs(gphi[i] - gn[i]) * kernel.exact((hi[i] - lo[i]) / 2)
        ours = arb_exact(ev.leaf_bound_box(lo, hi).upper())
        theirs = arb_exact(ub.upper())
        assert ours * (1 + Fraction(EPSILON_MARGIN)) >= theirs
        # and the float steering imitates it closely
        fb = ev.bounds_np(np.array([[float(v) for v in lo]]), np.array([[float(v) for v in hi]]))[0][0]
        assert abs(fb / float(ours) - 1) < 1e-5


def _dummy_result() -> dict[str, Any]:
    return {"epsilon": "0.01", "epsilon_float": 0.01, "lower": 0.0, "witness": [0.0, 0.0, 0.0], "tree": [-1], "leaves": 1,
            "ratio": 1.0, "status": "budget_exhausted", "seconds": 0.0,
            "worst_leaf": {"lower": [-3.2, -2.3, -1.6], "upper": [3.2, 2.3, 1.6], "bound": 1.0},
            "box": {"lower": ["-3.2", "-2.3", "-1.6"], "upper": ["3.2", "2.3", "1.6"]}, "inputs": ["z2", "z3", "v"],
            "target_ratio": 1.01}


# ------------------------------------------------------------------------------------------------
# seeded faults: the kernel must reject each
# ------------------------------------------------------------------------------------------------
def test_coarse_tree_accepted(quad: tuple[Any, ReluNetwork], coarse: EpsilonResult) -> None:
    model, net = quad
    assert coarse.status == "target_met" and coarse.leaves < 5000
    assert check(certificate(model, net, coarse)) == coarse.leaves


def test_kernel_rejects_epsilon_below_witness(quad: tuple[Any, ReluNetwork], coarse: EpsilonResult) -> None:
    model, net = quad
    low = repr(coarse.lower * 0.999)
    with pytest.raises(kernel.CheckFailure, match="exceeds epsilon") as exc:
        check(certificate(model, net, coarse, epsilon=low))
    assert exc.value.link == "epsilon"


def test_kernel_rejects_truncated_tree(quad: tuple[Any, ReluNetwork], coarse: EpsilonResult) -> None:
    model, net = quad
    tree = list(coarse.tree)[:-1]  # the last leaf removed
    with pytest.raises(kernel.CheckFailure, match="ends before the box is tiled"):
        check(certificate(model, net, coarse, proof={"epsilon_tree": tree}))


def test_kernel_rejects_dropped_subtree(quad: tuple[Any, ReluNetwork], coarse: EpsilonResult) -> None:
    model, net = quad
    tree = list(coarse.tree)
    # drop the right subtree of the root: the boxes it tiled are no longer covered
    left_end = preorder_subtree_end(tree, 1)
    dropped = tree[:left_end]
    with pytest.raises(kernel.CheckFailure) as exc:
        check(certificate(model, net, coarse, proof={"epsilon_tree": dropped}))
    assert exc.value.link == "epsilon"


def test_kernel_rejects_merged_subtree(quad: tuple[Any, ReluNetwork], coarse: EpsilonResult) -> None:
    """Replacing a split subtree by a single leaf keeps the tiling but the coarse leaf's enclosure
    exceeds epsilon."""
    model, net = quad
    tree = list(coarse.tree)
    merged = [-1] + tree[preorder_subtree_end(tree, 1):]  # left child of the root becomes a leaf
    merged = [tree[0]] + merged
    with pytest.raises(kernel.CheckFailure, match="exceeds epsilon"):
        check(certificate(model, net, coarse, proof={"epsilon_tree": merged}))


def test_kernel_rejects_perturbed_weight(quad: tuple[Any, ReluNetwork], coarse: EpsilonResult) -> None:
    model, net = quad
    W0 = np.array(net.weights[0])
    W0[3, 1] += 0.05
    bad = net.with_layers([W0, *net.weights[1:]], net.biases)
    with pytest.raises(kernel.CheckFailure, match="exceeds epsilon"):
        check(certificate(model, bad, coarse))


def test_kernel_rejects_inflated_witness(quad: tuple[Any, ReluNetwork], coarse: EpsilonResult) -> None:
    model, net = quad
    el = {"value": repr(coarse.lower * 1.001), "point": list(coarse.witness)}
    with pytest.raises(kernel.CheckFailure, match="not attained"):
        kernel.Certificate(certificate(model, net, coarse, epsilon_lower=el)).check_witnesses()


# ------------------------------------------------------------------------------------------------
# counterexample search
# ------------------------------------------------------------------------------------------------
def test_search_refutes_claim_below_witness(quad: tuple[Any, ReluNetwork], result: EpsilonResult) -> None:
    model, net = quad
    claim = Fraction(repr(result.lower)) * Fraction(99, 100)
    s = search_error_counterexample(model, net, claim, time_limit=60)
    assert s.status == "refuted" and s.verdict is Verdict.REFUTED
    assert s.point is not None and s.error is not None and s.error > float(claim)
    err, _ = point_error(model, net, list(s.point))  # re-evaluated independently
    assert err > claim
    # the trusted kernel accepts it as a refutation of the claimed epsilon
    cert = certificate(model, net, result, epsilon=str(claim), status="refuted",
                       counterexample={"kind": "epsilon", "point": list(s.point)})
    assert kernel.check_certificate(cert) == {"status": "refuted", "checked": True, "format": FORMAT}


def test_search_refutes_without_presampling(quad: tuple[Any, ReluNetwork], result: EpsilonResult) -> None:
    model, net = quad
    claim = Fraction(repr(result.lower)) * Fraction(999, 1000)
    s = search_error_counterexample(model, net, claim, presample=False, time_limit=60)
    assert s.status == "refuted"
    assert s.point is not None
    assert point_error(model, net, list(s.point))[0] > claim


def test_search_verifies_claim_above_certified(quad: tuple[Any, ReluNetwork], result: EpsilonResult) -> None:
    model, net = quad
    claim = Fraction(result.epsilon) * Fraction(105, 100)
    s = search_error_counterexample(model, net, claim, time_limit=120)
    assert s.status == "verified", s.reason
    assert s.upper is not None and result.lower <= s.upper <= float(claim)
    assert s.milps >= 1


def test_search_tiny_time_limit_is_inconclusive(quad: tuple[Any, ReluNetwork], result: EpsilonResult) -> None:
    model, net = quad
    claim = Fraction(result.epsilon) * Fraction(105, 100)
    s = search_error_counterexample(model, net, claim, time_limit=1e-3)
    assert s.status == "inconclusive" and s.verdict is Verdict.INCONCLUSIVE
    assert "time limit" in s.reason


def test_search_box_budget_is_inconclusive(quad: tuple[Any, ReluNetwork], result: EpsilonResult) -> None:
    model, net = quad
    s = search_error_counterexample(model, net, Fraction(result.epsilon), max_boxes=2, presample=False)
    assert s.status == "inconclusive"
    assert "budget" in s.reason


def test_refinement_has_no_clock_by_default(quad: tuple[Any, ReluNetwork], result: EpsilonResult,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    """Without ``time_limit`` the refinement stops at its target or its leaf budget only, so the
    tree is the same however slow the machine: here a clock that jumps 1,000 s at every reading."""
    import time as time_module

    real = time_module.perf_counter
    jumps = [0.0]

    def slow() -> float:
        jumps[0] += 1000.0
        return real() + jumps[0]

    model, net = quad
    monkeypatch.setattr(time_module, "perf_counter", slow)
    again = certify_epsilon(model, net)
    cut = certify_epsilon(model, net, time_limit=10.0)
    monkeypatch.undo()
    assert jumps[0] > 0
    assert again.tree == result.tree and again.epsilon == result.epsilon and again.status == "target_met"
    assert cut.status == "budget_exhausted" and cut.leaves < result.leaves  # the clock, when asked for, stops it


def _same(a: ErrorSearchResult, b: ErrorSearchResult) -> bool:
    """Two search results equal in everything but the seconds they took."""
    da, db = a.to_dict(), b.to_dict()
    da.pop("seconds", None)
    db.pop("seconds", None)
    return da == db


def test_search_node_budget_is_work_not_time(quad: tuple[Any, ReluNetwork], result: EpsilonResult,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    """A budget of MILP nodes ends the search the same way on every run (the second pass of
    ``verify certify`` relies on it for byte-identical certificates); a budget the search stays
    within changes nothing; each MILP is given what is left of it as HiGHS's node limit."""
    import verify.encoding.extremes as extremes

    model, net = quad
    limits: list[tuple[int | None, int | None]] = []  # (node limit given, nodes used)
    solve = extremes.network_extreme

    def spy(*args: Any, **kw: Any) -> Any:
        out = solve(*args, **kw)
        limits.append((kw.get("node_limit"), out[0].nodes))
        return out

    monkeypatch.setattr(extremes, "network_extreme", spy)
    claim = Fraction(result.epsilon)  # within 1 % of the witness: MILPs are needed
    free = search_error_counterexample(model, net, claim, time_limit=120)
    assert free.status == "verified" and free.milps >= 5, free.reason
    roomy = search_error_counterexample(model, net, claim, time_limit=120, max_nodes=100_000)
    assert _same(free, roomy)
    cut = [search_error_counterexample(model, net, claim, time_limit=120, max_nodes=3) for _ in range(2)]
    assert cut[0].status == "inconclusive" and "node budget 3 reached" in cut[0].reason, cut[0].reason
    assert 1 <= cut[0].milps <= 3 and cut[0].boxes < free.boxes
    assert _same(cut[0], cut[1])
    mine = limits[-cut[1].milps:]  # the second cut run's solves
    assert mine[0][0] == 3
    for (lim, used), (nxt, _) in zip(mine, mine[1:]):
        assert lim is not None and nxt == lim - max(1, used or 0)
    with pytest.raises(InputError, match="max_nodes"):
        search_error_counterexample(model, net, claim, max_nodes=0)


def test_candidates_are_judged_when_the_node_budget_ends_the_search(quad: tuple[Any, ReluNetwork], result: EpsilonResult,
                                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """A MILP's point is re-evaluated (offered as a witness, which reports a refutation) even when
    that MILP ends at the node budget: the search must not return before judging it. Relaxation
    bounds are made useless here so that boxes go to the (fake) MILP, which returns a point near
    the known worst one and uses every node."""
    import dataclasses

    import verify.bounds
    import verify.encoding.extremes as extremes
    from verify.encoding.extremes import ExtremeResult
    from verify.epsilon.witness import Witness

    model, net = quad
    bad = np.asarray(result.witness, dtype=float) * (1 - 2**-9)  # near the worst point, on no box's corner
    assert point_error(model, net, list(bad))[0] > Fraction(result.epsilon) * Fraction(96, 100)
    calls: list[int] = []
    offered: list[np.ndarray] = []
    for name in ("interval_bounds", "lp_tightened_bounds"):
        real = getattr(verify.bounds, name)
        monkeypatch.setattr(verify.bounds, name, lambda *a, _r=real, **k: dataclasses.replace(_r(*a, **k), output_upper=1e9))

    def fake(tnet: Any, bounds: Any, **kw: Any) -> Any:
        calls.append(kw["node_limit"])
        return ExtremeResult("max", "node_limit", 1e9, 1e9, bad, 1e9, 0.0, kw["node_limit"], 0), 0

    offer = Witness.offer

    def spy(self: Any, x: Any) -> Any:
        offered.append(np.asarray(x, dtype=float))
        return offer(self, x)

    monkeypatch.setattr(extremes, "network_extreme", fake)
    monkeypatch.setattr(Witness, "offer", spy)
    s = search_error_counterexample(model, net, Fraction(result.epsilon), presample=False, max_nodes=5, time_limit=120)
    assert calls == [5]  # one MILP took the whole budget
    assert s.status == "inconclusive" and "node budget 5 reached" in s.reason, s.reason
    assert any(np.array_equal(x, bad) for x in offered)  # its point was judged before the return


@settings(max_examples=30)
@given(net=networks(min_inputs=2, max_inputs=3, max_depth=2, max_width=4), data=st.data())
def test_tilted_network_is_n_minus_affine(net: ReluNetwork, data: st.DataObject) -> None:
    d = net.n_inputs
    a = np.array(data.draw(st.lists(st.integers(-8, 8).map(lambda k: k / 4), min_size=d, max_size=d)))
    sign = data.draw(st.sampled_from([1.0, -1.0]))
    lo, hi = -np.ones(d), np.ones(d)
    t = tilted_network(net, a, sign, lo, hi)
    X = np.random.default_rng(0).uniform(lo, hi, size=(200, d))
    np.testing.assert_allclose(t.forward(X), sign * (net.forward(X) - X @ a), atol=1e-9)


def test_tilted_milp_bounds_sampled_max(quad: tuple[Any, ReluNetwork]) -> None:
    from verify.bounds import lp_tightened_bounds
    from verify.encoding.extremes import network_extreme

    model, net = quad
    lo, hi = np.array([-1.0, -0.5, -0.4]), np.array([0.6, 0.7, 1.0])
    a = np.asarray(model.target_gradient((lo + hi) / 2))
    for sign in (1.0, -1.0):
        t = tilted_network(net, a, sign, lo, hi)
        ext, _ = network_extreme(t, lp_tightened_bounds(t, lo, hi), sense="max")
        assert ext.status == "optimal"
        X = np.random.default_rng(1).uniform(lo, hi, size=(20000, 3))
        assert ext.bound >= np.max(sign * (net.forward(X) - X @ a)) - 1e-9


def test_estimator_encloses_target(quad: tuple[Any, ReluNetwork]) -> None:
    model, _ = quad
    est = AffineEstimator(model)
    rng = np.random.default_rng(5)
    lo0, hi0 = model.workspace
    for _ in range(10):
        c = rng.uniform(lo0, hi0)
        h = rng.uniform(0.05, 1.0, 3)
        lo, hi = np.maximum(c - h, lo0), np.minimum(c + h, hi0)
        m, c0, a, rm, rp, _ = est.at(lo, hi)
        X = rng.uniform(lo, hi, size=(5000, 3))
        dev = model.target(X) - (c0 + (X - m) @ a)
        assert dev.min() >= -rm - 1e-15 and dev.max() <= rp + 1e-15


# ------------------------------------------------------------------------------------------------
# grid baseline
# ------------------------------------------------------------------------------------------------
def test_grid_estimate_is_below_certified(quad: tuple[Any, ReluNetwork], result: EpsilonResult) -> None:
    model, net = quad
    for n in (3, 9):
        g = grid_estimate(model, net, n)
        c = grid_estimate(model, net, n, centred=True)
        assert g.points == (n, n, n) and g.total == n**3
        assert c.value <= g.value <= result.epsilon_float
    with pytest.raises(InputError, match="points"):
        grid_estimate(model, net, 1)


# ------------------------------------------------------------------------------------------------
# domain errors, validation, round trips
# ------------------------------------------------------------------------------------------------
def test_domain_error_when_phi_u_undefined(tmp_path: Path, quad: tuple[Any, ReluNetwork]) -> None:
    _, net = quad
    folder = tmp_path / "quad_wide"
    folder.mkdir()
    text = (QUAD / "model.toml").read_text()
    wide = text.replace('z3 = ["-2.3", "2.3"]', 'z3 = ["-12", "12"]')
    assert wide != text
    (folder / "model.toml").write_text(wide)
    shutil.copy(QUAD / "network.json", folder / "network.json")
    model = load_model(folder, check=False)  # |nu| reaches 1.3 on this box
    with pytest.raises(DomainError, match="phi_u"):
        certify_epsilon(model, net)
    with pytest.raises(DomainError, match="phi_u"):
        search_error_counterexample(model, net, "0.01")


def test_input_validation(quad: tuple[Any, ReluNetwork]) -> None:
    model, net = quad
    other = ReluNetwork(("z1", "z2", "z3"), net.weights, net.biases)
    with pytest.raises(DimensionError, match="net.inputs"):
        certify_epsilon(model, other)
    with pytest.raises(InputError, match="target_ratio"):
        certify_epsilon(model, net, target_ratio=1.0)
    with pytest.raises(InputError, match="max_leaves"):
        certify_epsilon(model, net, max_leaves=0)
    with pytest.raises(DimensionError, match="lower, upper"):
        certify_epsilon(model, net, lower=[0, 0], upper=[1, 1])
    with pytest.raises(InputError, match="lower"):
        certify_epsilon(model, net, lower=[0, 0, 1], upper=[1, 1, 1])
    with pytest.raises(InputError, match="claimed"):
        search_error_counterexample(model, net, -1)
    with pytest.raises(InputError, match="claimed"):
        search_error_counterexample(model, net, float("nan"))
    with pytest.raises(InputError, match="margin"):
        certify_epsilon(model, net, margin=-1e-6)
    with pytest.raises(InputError, match="digits"):
        certify_epsilon(model, net, digits=0)
    with pytest.raises(InputError, match="max_level"):
        certify_epsilon(model, net, max_level=2.5)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="margin_rel"):
        search_error_counterexample(model, net, "0.01", margin_rel=float("nan"))


def test_tolerances_are_keyword_defaults() -> None:
    """The stage's tolerances live in verify.numeric.tolerances and are the keyword defaults."""
    import inspect

    from verify.numeric import tolerances as tol

    sig = inspect.signature(certify_epsilon).parameters
    assert sig["margin"].default == tol.EPSILON_MARGIN and sig["digits"].default == tol.EPSILON_DIGITS
    assert sig["witness_backoff"].default == tol.EPSILON_WITNESS_BACKOFF
    assert sig["clarke_tol"].default == tol.EPSILON_CLARKE_STABLE_TOL
    ssig = inspect.signature(search_error_counterexample).parameters
    assert ssig["margin_abs"].default == tol.EPSILON_MILP_MARGIN_ABS
    assert ssig["margin_rel"].default == tol.EPSILON_MILP_MARGIN_REL


def test_import_loads_no_solver() -> None:
    """Importing the stage loads neither Pyomo, HiGHS nor scipy (they load when a search runs)."""
    import subprocess
    import sys

    code = "import sys, verify.epsilon; print(sorted(m for m in ('pyomo', 'highspy', 'scipy') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert out.stdout.strip() == "[]"


def test_budget_exhausted_is_labelled_and_still_sound(quad: tuple[Any, ReluNetwork]) -> None:
    model, net = quad
    r = certify_epsilon(model, net, max_leaves=200, rule="first")
    assert r.status == "budget_exhausted"
    assert r.leaves <= 200 and r.ratio > 1.01
    assert check(certificate(model, net, r)) == r.leaves


def test_sub_box(quad: tuple[Any, ReluNetwork]) -> None:
    """A box with a non-dyadic edge; its worst error lies on a ReLU kink (a ridge), where the
    first-order Clarke enclosure needs many thin boxes: a looser target keeps this test short."""
    model, net = quad
    r = certify_epsilon(model, net, lower=["-1", "-0.5", "0"], upper=["1", "0.5", "1/3"], target_ratio=1.1)
    assert r.box_upper[2] == "1/3" and r.box_lower == ("-1", "-0.5", "0")
    assert r.target_met and r.ratio <= 1.1
    assert check(certificate(model, net, r)) == r.leaves


def test_results_round_trip(coarse: EpsilonResult) -> None:
    d = json.loads(json.dumps(coarse.to_dict()))
    assert EpsilonResult.from_dict(d) == coarse
    s = ErrorSearchResult("verified", (1.0, 2.0), 0.5, "0.6", 0.55, 3, 2, 0.1, "ok")
    assert ErrorSearchResult.from_dict(json.loads(json.dumps(s.to_dict()))) == s


def test_progress_callback(quad: tuple[Any, ReluNetwork]) -> None:
    model, net = quad
    seen: list[tuple[int, float, float]] = []
    certify_epsilon(model, net, target_ratio=2.0, progress=lambda n, u, l: seen.append((n, u, l)))
    assert seen and all(u >= l > 0 for _, u, l in seen)
    assert [n for n, _, _ in seen] == sorted(n for n, _, _ in seen)


@pytest.mark.parametrize(
    ("q", "digits", "up", "expected"),
    [(Fraction(1, 3), 3, True, "0.334"), (Fraction(1, 3), 3, False, "0.333"), (Fraction(-1, 3), 2, True, "-0.33"),
     (Fraction(2300), 2, True, "2300"), (Fraction(123456789, 10**12), 4, True, "0.0001235")],
)
def test_round_decimal(q: Fraction, digits: int, up: bool, expected: str) -> None:
    s = round_decimal(q, digits, up=up)
    assert s == expected
    assert (Fraction(s) >= q) if up else (Fraction(s) <= q)


def test_exact_str() -> None:
    assert exact_str(Fraction(-16, 5)) == "-3.2"
    assert exact_str(Fraction(1, 3)) == "1/3"
    assert exact_str(Fraction(0)) == "0"
    assert exact_str(Fraction(5, 2)) == "2.5"


# ------------------------------------------------------------------------------------------------
# aircraft (sec, u_scale = 1e5), when its network is shipped
# ------------------------------------------------------------------------------------------------
AIRCRAFT_NET = ROOT / "models" / "aircraft" / "network.json"
needs_aircraft = pytest.mark.skipif(not AIRCRAFT_NET.is_file(), reason="models/aircraft/network.json not shipped")


def phi_u_system(model: Any) -> dict[str, Any]:
    """The system of an aircraft certificate (every definition: the kernel also parses f and g)."""
    return claim_system(model)


@pytest.fixture(scope="module")
def aircraft() -> tuple[Any, ReluNetwork, EpsilonResult]:
    model = load_model("aircraft")
    net = load_network(AIRCRAFT_NET)
    return model, net, certify_epsilon(model, net)


@needs_aircraft
def test_aircraft_certified_and_accepted(aircraft: tuple[Any, ReluNetwork, EpsilonResult]) -> None:
    model, net, res = aircraft
    assert res.target_met
    lo, hi = model.workspace
    X = np.random.default_rng(2).uniform(lo, hi, size=(200_000, 2))
    assert np.abs(model.target(X) - net.forward(X)).max() <= res.epsilon_float
    cert = certificate(model, net, res, system=phi_u_system(model))
    assert check(cert) == res.leaves


@needs_aircraft
def test_aircraft_kernel_full_system(aircraft: tuple[Any, ReluNetwork, EpsilonResult]) -> None:
    model, net, res = aircraft
    check(certificate(model, net, res))
