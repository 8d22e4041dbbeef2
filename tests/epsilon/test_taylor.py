"""Second-order (Taylor, kink-aware) leaves: the kernel's Hessian against finite differences, the
leaf bound against dense samples (inside boxes that straddle kinks), the search with both rules,
and seeded faults of the new leaf kind (a multiplier nudged or negative, the Hessian term shrunk,
a phase split dropped, an affine piece altered, children swapped), each rejected or detected."""

from __future__ import annotations

import copy
import json
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from flint import arb, ctx
from hypothesis import given, settings
from hypothesis import strategies as st

from verify.check import kernel, load_exact
from verify.check.expr import evaluate2, parse_expr
from verify.epsilon import certify_epsilon
from verify.epsilon.claim import error_bound_claim
from verify.epsilon.enclosure import BoxEvaluator
from verify.epsilon.taylor import TaylorLeaves, exact_leaf, piece_bound
from verify.network import ReluNetwork

ROOT = Path(__file__).resolve().parents[2]
QUAD = ROOT / "models" / "quad1d"


@pytest.fixture(scope="module")
def leaves(quad: tuple[Any, ReluNetwork]) -> TaylorLeaves:
    model, net = quad
    return TaylorLeaves(BoxEvaluator(model, net), error_bound_claim(model, net, "0", [-1]))


@pytest.fixture(scope="module")
def second(quad: tuple[Any, ReluNetwork]) -> Any:
    model, net = quad
    return certify_epsilon(model, net)


def kink_box(net: ReluNetwork, neuron: int, half: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A box of half-width ``half`` centred on a point of the kink of a first-layer neuron."""
    rng = np.random.default_rng(seed)
    W, b = np.asarray(net.weights[0]), np.asarray(net.biases[0])
    x = rng.uniform(-1, 1, size=W.shape[1])
    w = W[neuron]
    x = x - (w @ x + b[neuron]) / (w @ w) * w  # project onto w.x + b = 0
    return x - half, x + half


def sampled_max(model: Any, net: ReluNetwork, lo: np.ndarray, hi: np.ndarray, n: int = 4000, seed: int = 1) -> float:
    rng = np.random.default_rng(seed)
    X = rng.uniform(lo, hi, size=(n, lo.size))
    corners = np.array(np.meshgrid(*[[a, b] for a, b in zip(lo, hi)])).reshape(lo.size, -1).T
    X = np.vstack([X, corners, (lo + hi)[None, :] / 2])
    return float(np.max(np.abs(model.target(X) - net.forward(X))))


def fr(x: float) -> Fraction:
    return Fraction(x)


def propose(leaves: TaylorLeaves, lo: np.ndarray, hi: np.ndarray) -> dict[str, Any]:
    ev = leaves.ev
    grad_rad = ev.bounds_np(lo[None, :], hi[None, :])[3]
    leaf = leaves.estimate(lo[None, :], hi[None, :], grad_rad)[1][0]
    assert leaf is not None
    return leaf


def kernel_bound(leaves: TaylorLeaves, lo: np.ndarray, hi: np.ndarray, leaf: dict[str, Any]) -> Fraction:
    return leaves.rules.taylor_bound([fr(x) for x in lo], [fr(x) for x in hi], load_exact(json.dumps(leaf)))


# ------------------------------------------------------------------------------------------------
# the kernel's second-order forward mode
# ------------------------------------------------------------------------------------------------
FUNCS = ["sin", "cos", "tan", "sec", "asin", "acos", "atan", "sqrt", "exp", "log"]


@settings(max_examples=60, deadline=None)
@given(f=st.sampled_from(FUNCS), a=st.floats(-0.4, 0.4), b=st.floats(-0.4, 0.4), c=st.floats(-0.3, 0.3),
       x=st.floats(-0.5, 0.5), y=st.floats(-0.5, 0.5))
def test_hessian_encloses_finite_differences(f: str, a: float, b: float, c: float, x: float, y: float) -> None:
    """The Hessian of ``f(a x y + b x^2 + c y + 0.5) / (1 + x^2)`` at a point (a ball of zero
    width) contains the central finite-difference Hessian up to its truncation error."""
    src = f"{f}({a!r}*x*y + {b!r}*x**2 + {c!r}*y + 0.5)/(1 + x**2)"
    e = parse_expr(src, {"x": ("var", "x"), "y": ("var", "y")}, "t")
    import math

    fn = getattr(math, f) if f != "sec" else (lambda u: 1 / math.cos(u))

    def g(p: float, q: float) -> float:
        return fn(a * p * q + b * p * p + c * q + 0.5) / (1 + p * p)

    with ctx.workprec(80):
        v, grad, H = evaluate2(e, {"x": arb(fr(x).numerator) / fr(x).denominator, "y": arb(fr(y).numerator) / fr(y).denominator}, ["x", "y"])
    h = 1e-4
    fd = [[(g(x + h, y) - 2 * g(x, y) + g(x - h, y)) / h**2, 0.0], [0.0, (g(x, y + h) - 2 * g(x, y) + g(x, y - h)) / h**2]]
    fd[0][1] = fd[1][0] = (g(x + h, y + h) - g(x + h, y - h) - g(x - h, y + h) + g(x - h, y - h)) / (4 * h * h)
    assert abs(float(v.mid()) - g(x, y)) < 1e-12
    for i in range(2):
        for j in range(2):
            assert abs(float(H[i][j].mid()) - fd[i][j]) < 1e-4 * (1 + abs(fd[i][j])), (i, j, H[i][j], fd[i][j])
    assert abs(float(H[0][1].mid()) - float(H[1][0].mid())) < 1e-12


def test_hessian_of_phi_u_matches_finite_differences(quad: tuple[Any, ReluNetwork]) -> None:
    """The kernel's Hessian of phi_u (the embedded system) against finite differences of the
    model's own numpy evaluation, at points of the workspace."""
    model, net = quad
    claim = kernel._ErrorBoundClaim(load_exact(json.dumps(error_bound_claim(model, net, "0", [-1]))))
    rng = np.random.default_rng(3)
    lo, hi = np.array(model.workspace[0], dtype=float), np.array(model.workspace[1], dtype=float)
    h = 1e-4
    for x in rng.uniform(lo * 0.9, hi * 0.9, size=(5, 3)):
        with ctx.workprec(64):
            _, _, H = evaluate2(claim.phi, {n: arb(fr(v).numerator) / fr(v).denominator for n, v in zip(net.inputs, x)}, list(net.inputs))
        for i in range(3):
            for j in range(3):
                ei, ej = np.eye(3)[i] * h, np.eye(3)[j] * h
                pts = np.array([x + ei + ej, x + ei - ej, x - ei + ej, x - ei - ej])
                f = model.target(pts) * float(model.u_scale_exact)
                fd = (f[0] - f[1] - f[2] + f[3]) / (4 * h * h)
                assert abs(float(H[i][j].mid()) - fd) < 1e-4 * (1 + abs(fd))


# ------------------------------------------------------------------------------------------------
# the leaf bound
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("neuron", [0, 1, 2, 3, 4])
@pytest.mark.parametrize("half", [0.2, 0.05])
def test_leaf_bound_holds_on_kinks(quad: tuple[Any, ReluNetwork], leaves: TaylorLeaves, neuron: int, half: float) -> None:
    """On a box that straddles a kink, the kernel's second-order bound is >= the sampled sup error
    (soundness), and its excess over it shrinks quadratically with the box size."""
    model, net = quad
    lo, hi = kink_box(net, neuron, half, seed=neuron)
    leaf = propose(leaves, lo, hi)
    assert any("split" in n for n in leaf["taylor"])
    ub = float(kernel_bound(leaves, lo, hi, leaf))
    assert ub >= sampled_max(model, net, lo, hi)


def test_leaf_bound_converges_quadratically(quad: tuple[Any, ReluNetwork], leaves: TaylorLeaves) -> None:
    """Halving a kink-straddling box divides the excess of the bound over the sampled sup by four
    or more (at least 3.5 here); the first-order rule's excess is twenty times larger or more."""
    model, net = quad
    ev = leaves.ev
    excess2, excess1 = [], []
    for half in (0.08, 0.04, 0.02):
        lo, hi = kink_box(net, 1, half, seed=7)
        s = sampled_max(model, net, lo, hi, n=20000)
        excess2.append(float(kernel_bound(leaves, lo, hi, propose(leaves, lo, hi))) - s)
        excess1.append(ev_first(ev, lo, hi) - s)
    assert excess2[0] / excess2[1] > 3.5 and excess2[1] / excess2[2] > 3.5, excess2
    assert all(e1 > 20 * e2 for e1, e2 in zip(excess1, excess2)), (excess1, excess2)


def ev_first(ev: BoxEvaluator, lo: np.ndarray, hi: np.ndarray) -> float:
    return float(ev.leaf_bound_box([fr(x) for x in lo], [fr(x) for x in hi]).upper())


def test_exact_leaf_is_what_the_kernel_reads(leaves: TaylorLeaves, quad: tuple[Any, ReluNetwork]) -> None:
    model, net = quad
    lo, hi = kink_box(net, 2, 0.3, seed=5)
    leaf = propose(leaves, lo, hi)
    assert exact_leaf(leaf) == load_exact(json.dumps(leaf))


def test_piece_bound_lp_path_matches_vertices(monkeypatch: pytest.MonkeyPatch) -> None:
    """The LP route (used beyond MAX_VERTICES candidate vertices) and vertex enumeration give
    the same dual value."""
    import verify.epsilon.taylor as taylor

    rng = np.random.default_rng(4)
    for _ in range(10):
        c, r = rng.normal(size=3), rng.uniform(0.1, 1.0, size=3)
        rows = [(rng.normal(size=3), float(rng.uniform(0.0, 0.5))) for _ in range(3)]
        by_vertices = piece_bound(0.1, c, rows, r)[0]
        monkeypatch.setattr(taylor, "MAX_VERTICES", 0)
        by_lp = piece_bound(0.1, c, rows, r)[0]
        monkeypatch.undo()
        assert by_lp == pytest.approx(by_vertices, rel=1e-6, abs=1e-9)


def test_batched_multipliers_give_the_dual_optimum() -> None:
    """The pieces of a leaf solved together (:func:`_group_bounds`: the rows of each piece are the
    same up to the signs of whole rows, one set of inverted vertex systems, kept across calls) give
    the dual value of :func:`piece_bound` one by one, with valid multipliers (y >= 0, and the value
    is the weak-duality bound they give); columns of other rows or without a vertex fall back.
    Fails if the sign of a row is dropped, or the vertex selection ignores feasibility."""
    from itertools import product

    from verify.epsilon.taylor import VertexCache, _group_bounds

    rng = np.random.default_rng(11)
    cache = VertexCache()
    for trial in range(40):
        d = int(rng.integers(2, 6))
        k = int(rng.integers(1, 5))
        a = rng.normal(size=(k, d))
        f = rng.uniform(-0.3, 0.3, size=k)
        r = rng.uniform(0.1, 1.0, size=d)
        cols = []
        for signs in list(product((1.0, -1.0), repeat=k))[: 6]:  # pieces: each split row with its sign
            rows = [(s * a[i], -s * float(f[i])) for i, s in enumerate(signs)]
            c = rng.normal(size=d)
            for sg in (1.0, -1.0):
                cols.append((sg * 0.2, sg * c, rows))
        if trial % 5 == 0:  # a column with other rows: its own path
            cols.append((0.1, rng.normal(size=d), [(rng.normal(size=d), 0.2) for _ in range(k)]))
        got = _group_bounds(cols, r, cache)
        for (c0, c, rows), (val, y) in zip(cols, got):
            want, _ = piece_bound(c0, c, rows, r)
            assert all(v >= 0 for v in y) and len(y) == len(rows)
            A = np.array([aa for aa, _ in rows])
            b = np.array([bb for _, bb in rows])
            ya = np.array(y, dtype=float)
            assert val == pytest.approx(c0 + float(ya @ b) + float(np.abs(c - ya @ A) @ r), rel=1e-12, abs=1e-12)
            assert val == pytest.approx(want, rel=1e-5, abs=1e-8)


def test_proposals_do_not_depend_on_the_cache_or_the_chunks(quad: tuple[Any, ReluNetwork],
                                                            monkeypatch: pytest.MonkeyPatch) -> None:
    """The leaves proposed for a set of kink boxes are the same from a fresh TaylorLeaves and from
    one whose cache is warm (the boxes in reverse order first), and with one piece or 64 pieces a
    chunk, and with a cache too small to keep anything but the newest system: what a worker
    proposes does not depend on what it proposed before. Fails if the cache returned another
    key's systems, or a chunk dropped a piece's multipliers."""
    import verify.epsilon.taylor as taylor

    model, net = quad
    boxes = [kink_box(net, j % 5, h, seed=j) for j, h in enumerate([0.05, 0.12, 0.3, 0.5, 0.8, 1.2] * 2)]

    def run(order: list[int]) -> dict[int, str]:
        tl = TaylorLeaves(BoxEvaluator(model, net), error_bound_claim(model, net, "0", [-1]))
        out = {}
        for i in order:
            lo, hi = boxes[i]
            grad_rad = tl.ev.bounds_np(lo[None, :], hi[None, :])[3]
            out[i] = json.dumps(tl.estimate(lo[None, :], hi[None, :], grad_rad)[1][0])
        return out

    fresh = {i: run([i])[i] for i in range(len(boxes))}
    assert sum(1 for v in fresh.values() if "split" in v) >= 6  # kinks inside: pieces and multipliers
    assert run(list(range(len(boxes)))[::-1]) == fresh
    for chunk in (1, 64):
        monkeypatch.setattr(taylor, "_CHUNK", chunk)
        assert run(list(range(len(boxes)))) == fresh
    monkeypatch.setattr(taylor, "_CHUNK", 8)
    real = taylor.VertexCache.__init__
    monkeypatch.setattr(taylor.VertexCache, "__init__", lambda self, max_bytes=1: real(self, max_bytes))
    assert run(list(range(len(boxes)))) == fresh


def test_piece_bound_is_the_lp_optimum() -> None:
    """The multipliers of one, two and three split rows give the LP optimum (against the best of
    dense samples of the box cut by the rows)."""
    rng = np.random.default_rng(0)
    for k in (1, 2, 3):
        for _ in range(20):
            d = 3
            c = rng.normal(size=d)
            r = rng.uniform(0.1, 1.0, size=d)
            rows = [(rng.normal(size=d), float(rng.uniform(-0.2, 0.5))) for _ in range(k)]
            val, y = piece_bound(0.3, c, rows, r)
            assert all(v >= 0 for v in y)
            U = rng.uniform(-r, r, size=(200000, d))
            ok = np.all([U @ a <= bb for a, bb in rows], axis=0)
            if ok.any():
                best = 0.3 + float(np.max(U[ok] @ c))
                assert val >= best - 1e-9
                assert val <= best + 0.05 * (1 + abs(best))


# ------------------------------------------------------------------------------------------------
# the search
# ------------------------------------------------------------------------------------------------
def test_second_order_tree_is_small_and_checks(quad: tuple[Any, ReluNetwork], second: Any) -> None:
    model, net = quad
    first = certify_epsilon(model, net, rule="first", max_leaves=2000, target_ratio=1.05)
    assert second.target_met and second.ratio <= 1.01
    assert second.leaves < 1000 < first.leaves or first.status == "budget_exhausted"
    assert any(isinstance(t, dict) for t in second.tree)
    from verify.audit import kernel_check_epsilon

    assert kernel_check_epsilon(model, net, second.epsilon, second.tree) == second.leaves
    assert second.epsilon_float >= sampled_max(model, net, np.array([-3.2, -2.3, -1.6]), np.array([3.2, 2.3, 1.6]), n=50000)


def test_second_order_tree_is_deterministic(quad: tuple[Any, ReluNetwork], second: Any) -> None:
    model, net = quad
    again = certify_epsilon(model, net)
    assert json.dumps(list(again.tree)) == json.dumps(list(second.tree)) and again.epsilon == second.epsilon


def test_rule_is_validated(quad: tuple[Any, ReluNetwork]) -> None:
    from verify.errors import InputError

    model, net = quad
    with pytest.raises(InputError, match="rule"):
        certify_epsilon(model, net, rule="third")  # type: ignore[arg-type]


# ------------------------------------------------------------------------------------------------
# seeded faults of the new leaf kind
# ------------------------------------------------------------------------------------------------
def one_leaf_claim(model: Any, net: ReluNetwork, lo: np.ndarray, hi: np.ndarray, leaf: Any, eps: Fraction) -> dict[str, Any]:
    """A claim whose workspace is one box, tiled by one leaf (the model's workspace replaced)."""
    doc = error_bound_claim(model, net, str(eps), [leaf])
    doc["workspace"] = {"lower": [str(fr(x)) for x in lo], "upper": [str(fr(x)) for x in hi]}
    doc["system"] = dict(doc["system"], workspace={n: [str(fr(a)), str(fr(b))] for n, a, b in zip(net.inputs, lo, hi)})
    return doc


def check_claim(doc: dict[str, Any]) -> int:
    from verify.check import check_error_bound

    return check_error_bound(load_exact(json.dumps(doc)))


@pytest.fixture(scope="module")
def tight(quad: tuple[Any, ReluNetwork], leaves: TaylorLeaves) -> tuple[np.ndarray, np.ndarray, dict[str, Any], Fraction]:
    """A kink box, its proposed leaf (one split), and epsilon equal to the kernel's bound."""
    model, net = quad
    lo, hi = kink_box(net, 1, 0.1, seed=11)
    lo, hi = np.array([float(fr(x)) for x in lo]), np.array([float(fr(x)) for x in hi])
    leaf = propose(leaves, lo, hi)
    assert sum("split" in n for n in leaf["taylor"]) == 1
    return lo, hi, leaf, kernel_bound(leaves, lo, hi, leaf)


def test_tight_leaf_is_accepted(quad: tuple[Any, ReluNetwork], tight: Any) -> None:
    model, net = quad
    lo, hi, leaf, eps = tight
    assert check_claim(one_leaf_claim(model, net, lo, hi, leaf, eps)) == 1
    with pytest.raises(kernel.CheckFailure, match="exceeds epsilon"):
        check_claim(one_leaf_claim(model, net, lo, hi, leaf, eps * (1 - Fraction(1, 10**9))))


def binding(model: Any, net: ReluNetwork, lo: np.ndarray, hi: np.ndarray, leaf: dict[str, Any]) -> tuple[int, str]:
    """The (node position, multiplier key) of the piece and sign whose bound is the largest."""
    claim = kernel._ErrorBoundClaim(load_exact(json.dumps(error_bound_claim(model, net, "0", [-1]))))
    with ctx.workprec(kernel.PREC):
        bounds = claim.taylor_leaf([fr(x) for x in lo], [fr(x) for x in hi], load_exact(json.dumps(leaf)), None, "leaf")
    k = max(range(len(bounds)), key=lambda i: bounds[i].upper())
    pieces = [p for p, n in enumerate(leaf["taylor"]) if "y+" in n]
    return pieces[k // 2], ("y+", "y-")[k % 2]


def test_nudged_multiplier_is_rejected(quad: tuple[Any, ReluNetwork], tight: Any) -> None:
    """The multiplier of the binding piece and sign moved (relatively, or from 0) raises the bound
    above epsilon; a negative multiplier is refused whatever epsilon."""
    model, net = quad
    lo, hi, leaf, eps = tight
    pos, key = binding(model, net, lo, hi, leaf)
    y = leaf["taylor"][pos][key][0]
    for moved in ([y * 1.01 + 1e-3], [y * 0.99] if y > 0 else [1e-3]):
        bad = copy.deepcopy(leaf)
        bad["taylor"][pos][key] = moved
        with pytest.raises(kernel.CheckFailure, match="exceeds epsilon"):
            check_claim(one_leaf_claim(model, net, lo, hi, bad, eps))
    bad = copy.deepcopy(leaf)
    bad["taylor"][pos][key] = [-0.001]
    with pytest.raises(kernel.CheckFailure, match="non-negative"):
        check_claim(one_leaf_claim(model, net, lo, hi, bad, eps * 10))


def test_dropped_phase_split_is_rejected(quad: tuple[Any, ReluNetwork], tight: Any) -> None:
    model, net = quad
    lo, hi, leaf, eps = tight
    nodes = leaf["taylor"]
    dropped = {"taylor": [{"y+": [], "y-": []}]}  # the straddling neuron neither split nor proven
    with pytest.raises(kernel.CheckFailure, match="neither split nor of a sign proven"):
        check_claim(one_leaf_claim(model, net, lo, hi, dropped, eps * 10))
    with pytest.raises(kernel.CheckFailure):
        check_claim(one_leaf_claim(model, net, lo, hi, {"taylor": nodes[:2]}, eps * 10))  # a piece missing
    with pytest.raises(kernel.CheckFailure, match="after every phase"):
        check_claim(one_leaf_claim(model, net, lo, hi, {"taylor": nodes + [nodes[-1]]}, eps * 10))
    with pytest.raises(kernel.CheckFailure, match="split twice"):
        check_claim(one_leaf_claim(model, net, lo, hi, {"taylor": [nodes[0], nodes[0]] + nodes[1:]}, eps * 10))


def test_swapped_children_are_rejected(quad: tuple[Any, ReluNetwork], tight: Any) -> None:
    """The multipliers of the two pieces exchanged (the kernel reads the inactive piece first)."""
    model, net = quad
    lo, hi, leaf, eps = tight
    n = leaf["taylor"]
    swapped = {"taylor": [n[0], n[2], n[1]]}
    assert n[1] != n[2]
    with pytest.raises(kernel.CheckFailure, match="exceeds epsilon"):
        check_claim(one_leaf_claim(model, net, lo, hi, swapped, eps))


def test_altered_affine_piece_is_rejected(quad: tuple[Any, ReluNetwork], tight: Any) -> None:
    """The network changed under the leaf: the output bias moved by 1e-7 against the binding sign
    (every affine piece shifted), or the split neuron's outgoing weight scaled on its active piece:
    the same leaf no longer proves the same epsilon."""
    model, net = quad
    lo, hi, leaf, eps = tight
    pos, key = binding(model, net, lo, hi, leaf)
    b_out = np.array(net.biases[-1], dtype=float)
    b_out[0] += 1e-7 if key == "y-" else -1e-7  # raises s (t - N) for the binding sign s
    bad = net.with_layers(list(net.weights), [*net.biases[:-1], b_out])
    with pytest.raises(kernel.CheckFailure, match="exceeds epsilon"):
        check_claim(one_leaf_claim(model, bad, lo, hi, leaf, eps))
    active = pos == max(p for p, n in enumerate(leaf["taylor"]) if "y+" in n)
    if active:
        rejected = 0
        for scale in (1.01, 0.99):
            W1 = np.array(net.weights[1])
            W1[0, 1] *= scale
            try:
                check_claim(one_leaf_claim(model, net.with_layers([net.weights[0], W1], net.biases), lo, hi, leaf, eps))
            except kernel.CheckFailure:
                rejected += 1
        assert rejected >= 1


def test_shrunk_hessian_would_be_detected(quad: tuple[Any, ReluNetwork], leaves: TaylorLeaves, monkeypatch: pytest.MonkeyPatch) -> None:
    """A kernel whose Taylor remainder were shrunk (Hessian scaled by 0) would accept bounds below
    the sampled sup on a box where the target curves: the soundness test above would fail."""
    model, net = quad
    lo, hi = np.array([-3.2, -2.3, -1.6]), np.array([0.0, 0.0, 0.0])
    leaf = propose(leaves, lo, hi)
    honest = float(kernel_bound(leaves, lo, hi, leaf))
    s = sampled_max(model, net, lo, hi, n=20000)
    assert honest >= s
    real = kernel.evaluate2

    def shrunk(*a: Any, **k: Any) -> Any:
        v, g, H = real(*a, **k)
        return v, g, [[h * 0 for h in row] for row in H]

    monkeypatch.setattr(kernel, "evaluate2", shrunk)
    assert float(kernel_bound(leaves, lo, hi, leaf)) < s


# ------------------------------------------------------------------------------------------------
# two hidden layers
# ------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def deep(quad: tuple[Any, ReluNetwork]) -> ReluNetwork:
    """The shipped network with a second hidden layer of 6 neurons (seeded), close to phi_u: layer
    2 passes layer 1 through (plus small perturbations), so both layers have kinks in the box."""
    _, net = quad
    rng = np.random.default_rng(12)
    W1, b1 = np.asarray(net.weights[0]), np.asarray(net.biases[0])
    Wo, bo = np.asarray(net.weights[1]), np.asarray(net.biases[1])
    n = W1.shape[0]
    W2 = np.vstack([np.eye(n), rng.normal(scale=0.3, size=(1, n))]) + rng.normal(scale=0.02, size=(n + 1, n))
    b2 = np.concatenate([np.zeros(n), [0.05]])
    Wo2 = np.hstack([Wo, [[0.02]]])
    return net.with_layers([W1, W2, Wo2], [b1, b2, bo])


def test_two_layer_tree_checks_and_bounds_samples(quad: tuple[Any, ReluNetwork], deep: ReluNetwork) -> None:
    """Second-order leaves with splits in the second layer: the kernel accepts the tree and the
    certified epsilon is >= the sampled sup; a leaf box's bound covers its samples."""
    model, _ = quad
    lo, hi = ["-1", "-0.5", "-0.4"], ["1", "0.5", "0.4"]
    r = certify_epsilon(model, deep, lower=lo, upper=hi, target_ratio=1.05)
    assert r.target_met
    leaves = [t for t in r.tree if isinstance(t, dict)]
    assert any(n.get("split", [0])[0] == 1 for t in leaves for n in t["taylor"]), "no second-layer split"
    doc = error_bound_claim(model, deep, r.epsilon, r.tree)
    doc["workspace"] = {"lower": lo, "upper": hi}
    doc["system"] = dict(doc["system"], workspace={n: [a, b] for n, a, b in zip(deep.inputs, lo, hi)})
    assert check_claim(doc) == r.leaves
    box_lo, box_hi = np.array([-1, -0.5, -0.4]), np.array([1, 0.5, 0.4])
    assert r.epsilon_float >= sampled_max(model, deep, box_lo, box_hi, n=40000)
