"""Invariance of X_K in the original coordinates (the paper's Fig. InvarianceTest), by simulation.

Quad1D with the paper's gain: at the paper's level 0.4329, at the level computed by level_qp on the
shipped network (epsilon 0.0023, a stand-in for the certified one) and at the direct certified
level, trajectories of the true nonlinear closed loop from 1000 states of X_K (half on its boundary)
decay at rate kappa, keep |u| <= u_bar and stay in X_K. A level 5x the paper's drives |u| above
u_bar (the check can fail)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from verify.errors import InputError
from verify.gains import Gain, load_gain
from verify.level.invariance import (
    InvarianceReport,
    V_x,
    mu_K,
    sample_ellipsoid,
    simulate_invariance,
)
from verify.level import LevelProblem, level_qp
from verify.model import FlatModel, load_model
from verify.network import load_network

PAPER_LEVEL = 0.4329
#: Stand-in for the certified epsilon of the shipped Quad1D network (another module certifies it).
EPSILON = 0.0023


@pytest.fixture(scope="module")
def quad() -> tuple[FlatModel, Gain]:
    model = load_model("quad1d")
    assert model.folder is not None
    return model, load_gain(model.folder, "paper_clf", model.A, model.B)


def assert_ok(rep: InvarianceReport) -> None:
    assert rep.all_ok
    assert rep.worst_decay_ratio <= 1.0
    assert rep.worst_input_ratio <= 1.0
    assert rep.max_V_over_c <= 1.0 + 1e-9
    assert rep.max_linear_deviation < 1e-7  # the maps agree with z' = (A+BK)z along the trajectories


def test_paper_level(quad: tuple[FlatModel, Gain]) -> None:
    rep = simulate_invariance(*quad, PAPER_LEVEL, samples=1000, t_final=10.0)
    assert rep.samples == rep.nonlinear == 1000 and rep.boundary == 500
    assert_ok(rep)
    # decay is visible: the worst ratio is below 1 at every t > 0 (rate about 0.14 > kappa = 0.01)
    assert rep.worst_decay_ratio < 0.9999
    # the paper's level is set by the workspace face |z2| <= 1.5, far inside the input limit
    assert rep.worst_input_ratio < 0.6


def test_level_qp_on_shipped_network(quad: tuple[FlatModel, Gain]) -> None:
    model, gain = quad
    net = load_network(model.network_path, inputs=model.network_inputs)
    lo, hi = model.workspace
    pb = LevelProblem(network=net, lower=lo, upper=hi, A=model.A, B=model.B, K=gain.K, P=gain.P,
                      kappa=gain.kappa, epsilon=EPSILON, u_bar=model.u_bar, u_scale=model.u_scale)
    level = level_qp(pb).level
    assert 1.0 < level < 1.76
    rep = simulate_invariance(model, gain, level, samples=1000, nonlinear=400, t_final=10.0, seed=1)
    assert rep.nonlinear == 400
    assert_ok(rep)
    assert rep.worst_input_ratio > 0.9  # the network constraint binds near the limit


def test_direct_certified_level(quad: tuple[FlatModel, Gain]) -> None:
    from verify.direct import direct_level

    res = direct_level(*quad, rel_tol=1e-2, directions=1024)
    rep = simulate_invariance(*quad, res.certified_level, samples=1000, nonlinear=300, seed=2)
    assert_ok(rep)
    assert rep.worst_input_ratio > 0.97


def test_seeded_fault_level_too_large(quad: tuple[FlatModel, Gain]) -> None:
    rep = simulate_invariance(*quad, 5 * PAPER_LEVEL, samples=1000, nonlinear=300, seed=3)
    assert not rep.all_ok
    assert rep.worst_input_ratio > 1.0
    model, gain = quad
    # the worst initial state does violate the input bound somewhere along its trajectory;
    # it starts in X_K (V_x <= c)
    x0 = rep.worst_input_state
    assert V_x(model, gain.P, x0)[0] <= 5 * PAPER_LEVEL * (1 + 1e-12)
    assert rep.worst_decay_ratio <= 1.0  # the decay itself is unaffected (the z-loop is linear)


def test_worst_state_reproduces(quad: tuple[FlatModel, Gain]) -> None:
    """The reported worst input ratio is reproduced by integrating that single initial state."""
    import scipy.integrate

    model, gain = quad
    rep = simulate_invariance(model, gain, 5 * PAPER_LEVEL, samples=200, seed=4)
    x0 = rep.worst_input_state

    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        u = mu_K(model, gain.K, x[None, :])
        return (model.f(x[None, :]) + model.g(x[None, :]) * u[:, None])[0]

    t = np.linspace(0.0, rep.t_final, rep.grid_points)
    sol = scipy.integrate.solve_ivp(rhs, (0.0, rep.t_final), x0, t_eval=t, rtol=1e-11, atol=1e-13, method="DOP853")
    umax = float(np.abs(mu_K(model, gain.K, sol.y.T)).max()) / model.u_bar
    assert umax == pytest.approx(rep.worst_input_ratio, rel=1e-7)


def test_sampler(quad: tuple[FlatModel, Gain]) -> None:
    _, gain = quad
    Z, nb = sample_ellipsoid(gain.P, 2.0, 400, boundary_fraction=0.25, rng=np.random.default_rng(0))
    q = np.einsum("ni,ij,nj->n", Z, gain.P, Z)
    assert nb == 100
    assert np.allclose(q[:nb], 2.0, rtol=1e-13)
    assert np.all(q[nb:] <= 2.0 * (1 + 1e-13))
    # uniform in the ellipsoid: the fraction inside the half level is about 2^{-3/2}
    frac = float(np.mean(q[nb:] <= 1.0))
    assert abs(frac - 2 ** -1.5) < 0.08


def test_to_dict_and_seeds(quad: tuple[FlatModel, Gain]) -> None:
    a = simulate_invariance(*quad, PAPER_LEVEL, samples=20, seed=(1, 2))
    b = simulate_invariance(*quad, PAPER_LEVEL, samples=20, seed=[1, 2])
    assert a.seeds == (1, 2)
    assert a.worst_input_ratio == b.worst_input_ratio  # deterministic
    d = json.loads(json.dumps(a.to_dict()))
    assert d["samples"] == 20 and d["all_ok"] is True and len(d["worst_input_state"]) == 3
    with pytest.raises(ValueError):
        a.worst_input_state[0] = 1.0  # read-only


def test_option_errors(quad: tuple[FlatModel, Gain]) -> None:
    with pytest.raises(InputError, match="samples"):
        simulate_invariance(*quad, PAPER_LEVEL, samples=0)
    with pytest.raises(InputError, match="boundary_fraction"):
        simulate_invariance(*quad, PAPER_LEVEL, boundary_fraction=1.5)
    with pytest.raises(InputError, match="t_final"):
        simulate_invariance(*quad, PAPER_LEVEL, t_final=-1.0)
    with pytest.raises(InputError, match="level"):
        simulate_invariance(*quad, math.nan)
    with pytest.raises(InputError, match="nonlinear"):
        simulate_invariance(*quad, PAPER_LEVEL, samples=10, nonlinear=11)
