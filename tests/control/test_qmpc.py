"""Quasi-infinite-horizon MPC: terminal ingredients by Chen and Allgöwer's procedure, and the runs."""

from __future__ import annotations

import numpy as np
import pytest

from verify.control.qmpc import ALPHA_BACKOFF, QMPC, terminal_ingredients

pytest.importorskip("casadi")  # the MPCs need the optional `control` extra


@pytest.fixture(scope="module")
def term(quad1d):
    return terminal_ingredients(quad1d)


def test_linearisation_and_lyapunov(term):
    A_expected = np.array([[0, 1, 0], [0, -0.3, 10], [0, 0, -5]])
    assert np.allclose(term.A, A_expected, atol=1e-14)
    assert np.allclose(term.B.ravel(), [0, 0, 5], atol=1e-14)
    AK = term.A + term.B @ term.K.reshape(1, 3)
    assert -np.max(np.linalg.eigvals(AK).real) > term.kappa > 0
    Qs = 10 * np.eye(3) + 10 * np.outer(term.K, term.K)
    res = (AK + term.kappa * np.eye(3)).T @ term.P + term.P @ (AK + term.kappa * np.eye(3)) + Qs
    assert np.abs(res).max() <= 1e-10 * np.abs(Qs).max()
    assert np.all(np.linalg.eigvalsh(term.P) > 0)


def test_terminal_region_conditions_on_samples(quad1d, term):
    assert term.alpha <= ALPHA_BACKOFF * term.alpha_input * (1 + 1e-12)
    rng = np.random.default_rng(1)
    W = rng.standard_normal((20000, 3))
    L = np.linalg.cholesky(term.P)
    X = (W / np.linalg.norm(W, axis=1, keepdims=True)) @ np.linalg.inv(L) * np.sqrt(term.alpha)  # x = L^-T w
    X *= rng.uniform(0, 1, (X.shape[0], 1)) ** (1 / 3)
    assert np.all(np.einsum("ij,jk,ik->i", X, term.P, X) <= term.alpha * (1 + 1e-12))
    assert np.all(np.abs(X @ term.K) <= quad1d.u_bar)
    AK = term.A + term.B @ term.K.reshape(1, 3)
    phi = quad1d.f(X) + quad1d.g(X) * (X @ term.K)[:, None] - X @ AK.T
    lhs = np.einsum("ij,jk,ik->i", X, term.P, phi)
    assert np.all(lhs <= term.kappa * np.einsum("ij,jk,ik->i", X, term.P, X))


@pytest.mark.parametrize("case", [1, 2])
def test_closed_loop(closed_loop, quad1d, case):
    r = closed_loop("qmpc", case)
    assert r.constraint_ok and np.all(np.abs(r.u) <= quad1d.u_bar)
    assert r.converged
    assert all(r.trace["feasible"])
    assert r.settings["horizon_steps"] == r.settings["horizon_search"]["used"]


def test_bad_options(quad1d, term):
    with pytest.raises(ValueError, match="horizon: expected a positive integer"):
        QMPC(quad1d, horizon=0, terminal=term)
    with pytest.raises(ValueError, match="substeps"):
        QMPC(quad1d, horizon=5, substeps=0, terminal=term)
