"""The minimax refit of the output layer: its LP is the Chebyshev optimum (against scipy's linprog,
an independent solve), it lowers the sampled sup and never raises it, keeps the hidden layers,
is deterministic, and the refitted network certifies a smaller epsilon; ``verify train`` runs it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.optimize import linprog

from verify.epsilon import certify_epsilon
from verify.errors import InputError
from verify.model import load_model
from verify.network import ReluNetwork, load_network
from verify.network.train import sampled_error
from verify.training import chebyshev_refit
from verify.training.minimax import _fit, _hidden

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def quad() -> tuple[Any, ReluNetwork]:
    return load_model("quad1d"), load_network(ROOT / "models" / "quad1d" / "network.json")


@pytest.fixture(scope="module")
def refit(quad: tuple[Any, ReluNetwork]) -> Any:
    model, net = quad
    lo, hi = model.workspace
    return chebyshev_refit(net, model.target, lo, hi)


def test_lp_is_the_chebyshev_optimum(quad: tuple[Any, ReluNetwork]) -> None:
    model, net = quad
    lo, hi = model.workspace
    X = np.random.default_rng(5).uniform(lo, hi, size=(400, 3))
    H, y = _hidden(net, X), model.target(X)
    sol = _fit(H, y)
    assert sol is not None
    v, t = sol
    assert np.max(np.abs(H @ v[:-1] + v[-1] - y)) == pytest.approx(t, rel=1e-6)
    n, h = H.shape
    A1 = np.hstack([H, np.ones((n, 1))])
    ref = linprog(np.r_[np.zeros(h + 1), 1.0], A_ub=np.vstack([np.c_[A1, -np.ones(n)], np.c_[-A1, -np.ones(n)]]),
                  b_ub=np.r_[y, -y], bounds=[(None, None)] * (h + 1) + [(0, None)], method="highs")
    assert ref.status == 0 and t == pytest.approx(ref.fun, rel=1e-6)


def test_refit_lowers_the_sampled_sup(quad: tuple[Any, ReluNetwork], refit: Any) -> None:
    model, net = quad
    lo, hi = model.workspace
    assert refit.sup_after <= refit.sup_before
    before, after = sampled_error(net, model.target, lo, hi, 41)[0], sampled_error(refit.network, model.target, lo, hi, 41)[0]
    assert after < 0.9 * before, (before, after)
    assert 1 <= refit.rounds <= 8 and refit.points > 6000
    for W0, W1 in zip(net.weights[:-1], refit.network.weights[:-1]):
        assert np.array_equal(np.asarray(W0), np.asarray(W1))


def test_refit_never_raises_the_validation_sup(quad: tuple[Any, ReluNetwork]) -> None:
    """Refitting an already refitted network keeps it when no candidate is better."""
    model, net = quad
    lo, hi = model.workspace
    V = np.random.default_rng(9).uniform(lo, hi, size=(5000, 3))
    once = chebyshev_refit(net, model.target, lo, hi, validation=V)
    twice = chebyshev_refit(once.network, model.target, lo, hi, validation=V)
    assert twice.sup_after <= once.sup_after + 1e-15
    assert twice.sup_after <= twice.sup_before


def test_refit_is_deterministic(quad: tuple[Any, ReluNetwork], refit: Any) -> None:
    model, net = quad
    lo, hi = model.workspace
    again = chebyshev_refit(net, model.target, lo, hi)
    assert np.array_equal(np.asarray(again.network.weights[-1]), np.asarray(refit.network.weights[-1]))
    assert again.history == refit.history


def test_refit_certifies_a_smaller_epsilon(quad: tuple[Any, ReluNetwork], refit: Any) -> None:
    model, net = quad
    e0 = certify_epsilon(model, net)
    e1 = certify_epsilon(model, refit.network)
    assert e1.target_met and e1.epsilon_float < 0.9 * e0.epsilon_float


def test_bad_box_is_refused(quad: tuple[Any, ReluNetwork]) -> None:
    model, net = quad
    with pytest.raises(InputError, match="refit"):
        chebyshev_refit(net, model.target, np.zeros(2), np.ones(2))


def test_verify_train_refits_by_default(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from verify.cli import main

    base = ["train", "quad1d", "--hidden", "5", "--mse-steps", "60", "--minimax-steps", "60", "--restarts", "1", "--seed", "3"]
    assert main([*base, "--out", str(tmp_path / "a.json"), "--json"]) == 0
    refit = json.loads(capsys.readouterr().out)
    assert main([*base, "--no-refit", "--out", str(tmp_path / "b.json"), "--json"]) == 0
    plain = json.loads(capsys.readouterr().out)
    assert plain["minimax_refit"] is None and refit["minimax_refit"]["rounds"] >= 1
    assert refit["sampled_max_error"] <= plain["sampled_max_error"]
    meta = load_network(tmp_path / "a.json").metadata["training"]
    assert meta["sampled_max_error_before_refit"] == plain["sampled_max_error"]


def test_training_point_sets_do_not_grow_with_the_dimension() -> None:
    """Grids up to the budget (three inputs keep their grids), samples with the corners beyond."""
    from verify.network.train import (
        MAX_GRID_POINTS,
        MAX_TRAIN_POINTS,
        TrainSettings,
        grid,
        point_set,
        train_network,
    )

    lo3, hi3 = -np.ones(3), np.ones(3)
    assert np.array_equal(point_set(lo3, hi3, 41, 0), grid(lo3, hi3, 41))
    lo6, hi6 = -np.ones(6), np.ones(6)
    P = point_set(lo6, hi6, 41, 0)
    assert P.shape == (MAX_GRID_POINTS + 64, 6) and np.all(np.abs(P) <= 1)
    assert np.array_equal(P, point_set(lo6, hi6, 41, 0))  # seeded
    assert point_set(lo6, hi6, 24, 1, MAX_TRAIN_POINTS).shape[0] == MAX_TRAIN_POINTS + 64
    res = train_network(lambda X: np.sin(X).sum(axis=1), [f"z{i + 1}" for i in range(6)], lo6, hi6,
                        settings=TrainSettings(hidden=(4,), mse_steps=5, minimax_steps=5, restarts=1))
    assert np.isfinite(res.sampled_max_error)


def test_parallel_restarts_give_the_same_network() -> None:
    """The seeded restarts in two worker processes train the same network, bit for bit."""
    from verify.network.train import TrainSettings, train_network

    model = load_model("quad1d")
    lo, hi = model.workspace
    s = TrainSettings(hidden=(4,), mse_steps=30, minimax_steps=30, restarts=2)
    one = train_network(model.target, model.network_inputs, lo, hi, settings=s, jobs=1)
    two = train_network(model.target, model.network_inputs, lo, hi, settings=s, jobs=2)
    assert one.history == two.history
    for a, b in zip(one.network.weights + one.network.biases, two.network.weights + two.network.biases):
        assert np.array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.parametrize("hidden", [(7,), (6, 5)])
def test_written_out_backward_equals_torch_autograd(hidden: tuple[int, ...]) -> None:
    """The training step's hand-written chain rule (feature-major, in-place ReLU) gives torch's
    autograd gradients of both losses, including at exactly-zero pre-activations; a wrong mask or
    a transposed product would fail it."""
    import torch

    from verify.network.train import _backward, _forward

    torch.manual_seed(3)
    sizes = [3, *hidden, 1]
    lins = [torch.nn.Linear(a, b).double() for a, b in zip(sizes[:-1], sizes[1:])]
    X = torch.rand(400, 3, dtype=torch.float64) * 2 - 1
    X[:5] = 0.0
    with torch.no_grad():
        lins[0].bias[:2] = 0.0  # pre-activations exactly 0 on the first rows: the kink's subgradient
    y = torch.sin(3 * X).sum(1)

    def autograd_reference(loss_of):
        h = X
        for k, lin in enumerate(lins):
            h = lin(h)
            if k < len(lins) - 1:
                h = torch.relu(h)
        grads = torch.autograd.grad(loss_of(h[:, 0]), [q for lin in lins for q in (lin.weight, lin.bias)])
        return [g.clone() for g in grads]

    def pnorm(out):
        e = torch.abs(out - y)
        m = e.max().detach()
        return m * torch.mean((e / m) ** 24.0) ** (1.0 / 24.0)

    for loss_of in (lambda out: torch.mean((out - y) ** 2), pnorm):
        ref = autograd_reference(loss_of)
        out, acts = _forward(lins, X.t().contiguous())
        out.requires_grad_(True)
        loss_of(out).backward()
        _backward(lins, acts, out.grad)
        got = [q.grad for lin in lins for q in (lin.weight, lin.bias)]
        for a, b in zip(ref, got):
            assert a.shape == b.shape
            assert torch.allclose(a, b, rtol=1e-12, atol=1e-15)


def test_search_rounds_count_the_points_found_in_the_sup(quad: tuple[Any, ReluNetwork], refit: Any) -> None:
    """A point a search finds above the sup joins the validation set: the reported sup is at least
    the returned network's error there (a refit that dropped it would report the sampled sup, far
    below), and an oracle that finds nothing leaves the sampled refit unchanged."""
    model, net = quad
    lo, hi = model.workspace
    p0 = np.array([0.7, -0.4, 0.3])

    def spiked(X: np.ndarray) -> np.ndarray:  # a bump no sample of the box meets (width 0.01)
        return model.target(X) + 0.05 * np.exp(-np.sum((np.atleast_2d(X) - p0) ** 2, axis=1) / 1e-4)

    asked: list[float] = []

    def oracle(n: ReluNetwork, sup: float) -> np.ndarray | None:
        asked.append(sup)
        return p0 if abs(float(n.forward(p0[None])[0] - spiked(p0[None])[0])) > sup else None

    res = chebyshev_refit(net, spiked, lo, hi, worst_point=oracle, search_rounds=3)
    plain = chebyshev_refit(net, spiked, lo, hi)
    assert plain.sup_after < 0.01  # the samples miss the bump
    assert res.search_points >= 1 and res.search_rounds == len(asked) <= 3
    err_p0 = abs(float(res.network.forward(p0[None])[0] - spiked(p0[None])[0]))
    assert res.sup_after >= err_p0 > 0.01
    assert asked[0] == plain.sup_after  # the search starts from the sampled refit
    # sup_before is the original layer's sup on the same enlarged set: never below sup_after
    err0 = abs(float(net.forward(p0[None])[0] - spiked(p0[None])[0]))
    assert res.sup_before >= max(err0, res.sup_after)
    same = chebyshev_refit(net, model.target, lo, hi, worst_point=lambda n, s: None, search_rounds=1)
    assert same.search_rounds == 1 and same.search_points == 0
    assert same.network.weights[-1].tobytes() == refit.network.weights[-1].tobytes()
    assert same.sup_after == refit.sup_after
    again = chebyshev_refit(net, spiked, lo, hi, worst_point=oracle, search_rounds=3)
    assert again.network.weights[-1].tobytes() == res.network.weights[-1].tobytes()


def test_error_search_oracle_finds_points_above_and_none_far_above(quad: tuple[Any, ReluNetwork]) -> None:
    """verify train's oracle (the second pass's error search): below the witnessed error it returns
    a point whose error really exceeds the sup asked about; far above the certified epsilon
    (proofs/quad1d.json: 0.00234) it returns None."""
    from verify.training.fit import search_above

    model, net = quad
    find = search_above(model)
    p = find(net, 0.001)
    assert p is not None and p.shape == (3,)
    assert abs(float(net.forward(p[None])[0] - model.target(p[None])[0])) > 0.001
    assert find(net, 0.01) is None


def test_refit_lp_is_retried_at_highs_default_tolerance(quad: tuple[Any, ReluNetwork], monkeypatch: pytest.MonkeyPatch) -> None:
    """A Chebyshev LP HiGHS ends in an error at 1e-9 (seen on a 3-32-1 Quad1D refit: "Not Set") is
    solved again at the retry tolerance instead of ending the exchange loop."""
    from verify.numeric.tolerances import LP_FEASIBILITY_TOL, REFIT_LP_RETRY_TOL
    from verify.solvers import lp as lp_mod
    from verify.training import minimax

    model, net = quad
    X = np.random.default_rng(5).uniform(*model.workspace, size=(300, 3))
    H, y = _hidden(net, X), model.target(X)
    tols: list[float] = []
    real = lp_mod.solve_lp

    def flaky(*args: Any, feas_tol: float = LP_FEASIBILITY_TOL, **kw: Any) -> Any:
        tols.append(feas_tol)
        if feas_tol == LP_FEASIBILITY_TOL:
            return lp_mod.LPResult("error", message="Not Set")
        return real(*args, feas_tol=feas_tol, **kw)

    monkeypatch.setattr(minimax, "solve_lp", flaky)
    sol = _fit(H, y)
    assert tols == [LP_FEASIBILITY_TOL, REFIT_LP_RETRY_TOL]
    assert sol is not None and np.max(np.abs(H @ sol[0][:-1] + sol[0][-1] - y)) == pytest.approx(sol[1], rel=1e-5)


def test_verify_train_search_rounds(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """`verify train --search-rounds K` runs the error search after the sampled rounds: a barely
    trained 3-neuron network has points above its sampled sup, the search finds them, the counts
    reach the JSON, the network's metadata and the printed line; the default runs none."""
    from verify.cli import main

    base = ["train", "quad1d", "--hidden", "3", "--mse-steps", "40", "--minimax-steps", "0", "--restarts", "1", "--seed", "1"]
    assert main([*base, "--search-rounds", "2", "--out", str(tmp_path / "a.json"), "--json"]) == 0
    rf = json.loads(capsys.readouterr().out)["minimax_refit"]
    assert rf["search_rounds"] == 2 and rf["search_points"] == 2  # the search finds a point in each round
    meta = load_network(tmp_path / "a.json").metadata["training"]["minimax_refit"]
    assert meta["search_rounds"] == rf["search_rounds"] and meta["search_points"] == rf["search_points"]
    assert main([*base, "--search-rounds", "1", "--out", str(tmp_path / "b.json")]) == 0
    assert "1 search round:" in capsys.readouterr().out
    assert main([*base, "--out", str(tmp_path / "c.json"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["minimax_refit"]["search_rounds"] == 0


def test_search_rounds_need_the_refit_and_survive_a_failing_search(quad: tuple[Any, ReluNetwork], tmp_path: Path,
                                                                   capsys: pytest.CaptureFixture[str]) -> None:
    """`--search-rounds` with `--no-refit` is a usage error (exit 2, one line, no file); a search that
    fails on the model (a domain error) ends the search rounds, it does not lose the training."""
    from verify.cli import main
    from verify.errors import DomainError
    from verify.training import fit

    out = tmp_path / "n.json"
    assert main(["train", "quad1d", "--hidden", "3", "--no-refit", "--search-rounds", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--search-rounds" in err[0] and not out.exists()

    model, net = quad

    def broken(*args: Any, **kw: Any) -> Any:
        raise DomainError("phi_u undefined near the workspace's edge")

    import verify.epsilon.search as search_mod

    orig = search_mod.search_error_counterexample
    search_mod.search_error_counterexample = broken
    try:
        assert fit.search_above(model)(net, 0.0) is None
    finally:
        search_mod.search_error_counterexample = orig
