"""CLF-QP (eq:CLFgeneral): the closed form is the QP's minimiser, and the closed loop of case 1.

Sampling tolerance. The CLF condition V' <= -kappa V holds at every sample instant (checked to
round-off); between samples the input is held, so V may rise by O(dt^2) over a period. Measured at
dt = 0.02: at most 7.0e-4 V_k (at the first step, where u_d is far from the held state); the test
allows SAMPLING_TOL_REL = 0.1 dt = 2e-3 relative per step, and checks that the rise is a sampling
effect by halving dt (it shrinks at least fourfold, like dt^2).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from verify.control import CLFController, NotApplicableError, run
from verify.control.clf import PAPER_K_LQR
from verify.gains import load_gain

DT = 0.02
SAMPLING_TOL_REL = 0.1 * DT


@pytest.fixture(scope="module")
def clf(quad1d, clf_cert):
    return CLFController(quad1d, clf_cert, K_desired=PAPER_K_LQR)


def lie_terms(model, P, kappa, x):
    X = np.asarray(x, dtype=float)
    z = model.phi_x_inv(X)
    J = model.phi_x_inv_jacobian(X)
    grad = J.T @ (P + P.T) @ z
    return float(grad @ model.f(X)), float(grad @ model.g(X)), float(z @ P @ z)


def test_desired_gain_is_the_papers(quad1d):
    assert load_gain(quad1d.folder, "lqr", quad1d.A, quad1d.B).K.tolist() == list(PAPER_K_LQR)


@settings(max_examples=60, deadline=None)
@given(x=st.tuples(st.floats(-3, 3), st.floats(-1.5, 1.5), st.floats(-0.15, 0.15)))
def test_closed_form_is_the_qp_minimiser(quad1d, clf_cert, x):
    ctrl = CLFController(quad1d, clf_cert, K_desired=PAPER_K_LQR)
    a, b, V = lie_terms(quad1d, clf_cert.P, clf_cert.kappa, x)
    u = ctrl.step(x)
    d = ctrl.diagnostics()
    assert d["V"] == pytest.approx(V, rel=1e-12, abs=1e-15)
    grid = np.linspace(-quad1d.u_bar, quad1d.u_bar, 20001)
    feas = grid[a + b * grid <= -clf_cert.kappa * V]
    if feas.size == 0:  # empty feasible set (possible only outside X_K): the nominal law is applied
        assert d["fallback"] and V > clf_cert.level * 0.99
        return
    assert not d["fallback"]
    assert abs(u) <= quad1d.u_bar
    assert a + b * u <= -clf_cert.kappa * V + 1e-12 * (1 + abs(a))
    best = feas[np.argmin((feas - d["u_d"]) ** 2)]
    assert (u - d["u_d"]) ** 2 <= (best - d["u_d"]) ** 2 + 1e-12


def test_case_1_closed_loop(closed_loop, quad1d, clf_cert):
    r = closed_loop("clf", 1)
    assert r.x.shape == (r.u.size + 1, 3) and r.x[0].tolist() == [-2.0, -0.5, 0.085]
    assert r.constraint_ok and np.all(np.abs(r.u) <= quad1d.u_bar)
    assert r.converged
    V = np.array(r.trace["V"])
    assert V[0] == pytest.approx(0.5688, abs=1e-4)  # inside X_K (level 1.68), outside the paper's 0.4329
    assert np.all(V <= clf_cert.level)
    assert not any(r.trace["fallback"])
    assert np.all(np.diff(V) <= SAMPLING_TOL_REL * V[:-1])
    assert V[-1] <= 1e-8 * V[0]
    # the CLF condition holds exactly at every sample instant
    for k in range(0, r.u.size, 25):
        a, b, Vk = lie_terms(quad1d, clf_cert.P, clf_cert.kappa, r.x[k])
        assert a + b * r.u[k] <= -clf_cert.kappa * Vk + 1e-10


def test_rise_between_samples_is_a_sampling_effect():
    rises = []
    for dt in (0.02, 0.01):
        r = run("quad1d", "clf", case=1, dt=dt, t_final=1.0)
        V = np.array(r.trace["V"])
        rises.append(max(float(np.max(np.diff(V))), 0.0))
    assert rises[1] <= rises[0] / 4


def test_case_2_is_not_applicable(quad1d, clf_cert):
    ctrl = CLFController(quad1d, clf_cert, K_desired=PAPER_K_LQR)
    with pytest.raises(NotApplicableError, match=r"V_x\(x0\) = 21\.97.* above the certified level 1\.68"):
        ctrl.reset([-10.0, -0.15, 0.0])


def test_bad_options(quad1d, clf_cert):
    with pytest.raises(ValueError, match="K_desired: expected 3 finite numbers"):
        CLFController(quad1d, clf_cert, K_desired=[1.0, 2.0])
    with pytest.raises(ValueError, match="kappa: expected a positive number"):
        CLFController(quad1d, clf_cert, K_desired=PAPER_K_LQR, kappa=0.0)
