"""The invariant level: per-region QPs and the branch-and-bound MIQP agree, closed forms hold,
the level is tight (sampled points inside satisfy the constraint, a slightly larger ellipsoid
does not), and ill-posed problems are rejected with one-line errors."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from verify.cli.app import main
from verify.errors import DimensionError, IllPosedError, InputError
from verify.level import LevelProblem, input_map, level_miqp, level_qp, workspace_faces
from verify.network import ReluNetwork


def brunovsky(n: int) -> tuple[np.ndarray, np.ndarray]:
    A = np.eye(n, k=1)
    B = np.zeros((n, 1))
    B[-1, 0] = 1.0
    return A, B


def random_problem(seed: int, *, depth: int = 1, n: int = 3) -> LevelProblem:
    rng = np.random.default_rng(seed)
    inputs = tuple(f"z{i}" for i in range(2, n + 1)) + ("v",) if seed % 2 else tuple(f"z{i}" for i in range(1, n + 1)) + ("v",)
    d = len(inputs)
    sizes = [d] + [int(rng.integers(2, 7)) for _ in range(depth)] + [1]
    W = [rng.normal(size=(b, a)) / math.sqrt(a) for a, b in zip(sizes[:-1], sizes[1:])]
    b = [rng.normal(size=s) * 0.5 for s in sizes[1:]]
    net = ReluNetwork(inputs, tuple(W), tuple(b))
    L = rng.normal(size=(n, n))
    P = L @ L.T + 0.2 * np.eye(n)
    P = (P + P.T) / 2
    K = -rng.uniform(0.2, 2.0, size=n)
    lower = -rng.uniform(0.5, 3.0, size=d)
    upper = rng.uniform(0.5, 3.0, size=d)
    y0 = abs(float(net.forward(np.zeros(d))))
    u_bar = y0 + float(rng.uniform(0.2, 1.5))
    A, B = brunovsky(n)
    return LevelProblem(network=net, lower=lower, upper=upper, A=A, B=B, K=K, P=P, kappa=0.01,
                        epsilon=0.0, u_bar=u_bar)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10**6), depth=st.integers(1, 2))
def test_qp_and_miqp_agree(seed: int, depth: int) -> None:
    pb = random_problem(seed, depth=depth)
    a, b = level_qp(pb), level_miqp(pb)
    assert a.level == pytest.approx(b.level, rel=1e-9, abs=1e-12)
    assert a.active["kind"] == b.active["kind"] or a.level == pytest.approx(b.level, rel=1e-9)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10**6))
def test_level_is_tight(seed: int) -> None:
    pb = random_problem(seed)
    res = level_qp(pb)
    c, zs = res.level, res.witness
    assert float(zs @ pb.P @ zs) == pytest.approx(c, rel=1e-7)
    T = pb.T
    # points of E(P, c) satisfy the tightened constraint and stay in the workspace
    rng = np.random.default_rng(seed)
    Lc = np.linalg.cholesky(np.linalg.inv(pb.P))
    u = rng.normal(size=(2000, pb.n))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    r = rng.uniform(0, 1, size=(2000, 1)) ** (1 / pb.n)
    Z = np.vstack([(r * u) @ Lc.T * math.sqrt(c), u @ Lc.T * math.sqrt(c)])  # interior and boundary
    X = Z @ T.T
    assert np.all(X <= pb.upper + 1e-9) and np.all(X >= pb.lower - 1e-9)
    assert np.all(np.abs(pb.network.forward(X)) <= pb.bound + 1e-9)
    # the witness scaled by (1 + 1e-6) violates: outside the workspace or beyond the bound
    x = T @ (zs * (1 + 1e-6))
    outside = np.any(x > pb.upper) or np.any(x < pb.lower)
    assert outside or abs(float(pb.network.forward(x))) > pb.bound


def test_affine_network_matches_half_space_closed_form() -> None:
    # one neuron that is active on the whole workspace: N(x) = w.x + b1 + b2 exactly
    A, B = brunovsky(3)
    w = np.array([0.4, -0.3, 0.2])
    net = ReluNetwork(("z1", "z2", "z3", "v"), (np.array([[*w, 0.1]]),), (np.array([10.0]),))
    net = ReluNetwork(net.inputs, (np.array([[*w, 0.1]]), np.array([[1.0]])), (np.array([10.0]), np.array([-10.05])))
    P = np.array([[2.0, 0.3, 0.1], [0.3, 1.5, 0.2], [0.1, 0.2, 1.0]])
    K = np.array([-1.0, -2.0, -1.5])
    big = np.full(4, 50.0)
    pb = LevelProblem(network=net, lower=-big, upper=big, A=A, B=B, K=K, P=P, kappa=0.01, epsilon=0.0, u_bar=0.5)
    T = input_map(net.inputs, K, 3)
    a = np.array([*w, 0.1]) @ T
    c0 = 10.0 - 10.05
    Pinv = np.linalg.inv(P)
    q = float(a @ Pinv @ a)
    expected = min((0.5 - c0) ** 2, (0.5 + c0) ** 2) / q
    for f in (level_qp, level_miqp):
        res = f(pb)
        assert res.level == pytest.approx(expected, rel=1e-10)
        assert res.active["kind"] == "network"


def test_workspace_face_closed_form_is_the_paper_cap() -> None:
    # the paper's P: the face z2 = 1.5 caps the level at 1.5^2 / (P^-1)_22 = 0.43298
    P = np.array([[0.214, 0.307, 0.394], [0.307, 0.728, 0.797], [0.394, 0.797, 1.290]])
    A, B = brunovsky(3)
    K = -P[2]
    net = ReluNetwork(("z2", "z3", "v"), (np.zeros((1, 3)), np.zeros((1, 1))), (np.zeros(1), np.zeros(1)))
    pb = LevelProblem(network=net, lower=np.array([-1.5, -1.1, -0.75]), upper=np.array([1.5, 1.1, 0.75]),
                      A=A, B=B, K=K, P=P, kappa=0.01, epsilon=0.0026, u_bar=0.1745)
    faces = workspace_faces(pb)
    best = min(faces, key=lambda f: f[0])
    assert best[0] == pytest.approx(1.5**2 / np.linalg.inv(P)[1, 1], rel=1e-12)
    assert best[0] == pytest.approx(0.43298, abs=1e-5)
    assert best[2]["input"] == "z2"
    res = level_qp(pb)
    assert res.level == pytest.approx(best[0], rel=1e-12)
    assert res.active["kind"] == "workspace"


def _problem_dict() -> dict:
    pb = random_problem(7)
    return pb.to_dict()


@pytest.mark.parametrize(
    "mutate, exc, match",
    [
        (lambda d: d.__setitem__("P", [[1, 0, 0], [0, 1, 0]]), DimensionError, "P: expected shape 3x3"),
        (lambda d: d["P"][0].__setitem__(1, d["P"][0][1] + 0.5), IllPosedError, "P: not symmetric"),
        (lambda d: d.__setitem__("P", [[1, 0, 0], [0, -1, 0], [0, 0, 1]]), IllPosedError, "P: not positive definite"),
        (lambda d: d.__setitem__("K", [1.0, 2.0]), DimensionError, "K: expected shape 3"),
        (lambda d: d.__setitem__("B", [[0], [1]]), DimensionError, "B: expected shape 3x1"),
        (lambda d: d["workspace"].__setitem__("lower", [0.1] * len(d["workspace"]["lower"])), IllPosedError, "does not contain the origin"),
        (lambda d: d.__setitem__("epsilon", d["u_bar"] + 1), IllPosedError, "epsilon: .* >= u_bar/u_scale"),
        (lambda d: d.__setitem__("K", [1.0, float("nan"), 2.0]), InputError, r"K\[1\]: expected a finite number, found nan"),
        (lambda d: d.pop("kappa"), InputError, "missing key 'kappa'"),
    ],
)
def test_bad_problem(mutate, exc, match: str) -> None:  # type: ignore[no-untyped-def]
    d = _problem_dict()
    mutate(d)
    with pytest.raises(exc, match=match):
        LevelProblem.from_dict(d)


def test_cli_level_json_and_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "problem.json"
    p.write_text(json.dumps(_problem_dict()))
    # the random K, P fail the decay condition: the level is then only geometric, and says so
    assert main(["level", str(p), "--method", "both", "--json"]) == 2
    assert "K: fails the decay condition" in capsys.readouterr().err
    assert main(["level", str(p), "--method", "both", "--json", "--geometric"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"level", "witness", "active"} <= set(out) and out["geometric_only"] is True
    assert out["agreement_rel"] < 1e-9
    d = _problem_dict()
    d["P"] = [[1, 0, 0], [0, -1, 0], [0, 0, 1]]
    p.write_text(json.dumps(d))
    assert main(["level", str(p)]) == 2
    err = capsys.readouterr().err
    assert "P: not positive definite" in err and len(err.strip().splitlines()) == 1
    p.write_text("{oops")
    assert main(["level", str(p)]) == 2
