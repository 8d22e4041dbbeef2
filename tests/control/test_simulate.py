"""The closed-loop harness: true plant with zero-order hold, timing array, flags, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from verify.control import FastModel, simulate
from verify.control.simulate import case_state, run
from verify.errors import InputError


class Constant:
    name = "constant"

    def __init__(self, u):
        self.u = u

    def reset(self, x0):
        pass

    def step(self, x):
        return self.u

    def diagnostics(self):
        return {"seen": 1}

    def settings(self):
        return {"u": self.u}


class Linear(Constant):
    """u = -k x3: zero-order hold differs from the continuous law, and the harness must hold it."""

    def step(self, x):
        return -0.5 * x[2]


def test_constant_input_matches_one_continuous_integration(quad1d):
    x0 = [-2.0, -0.5, 0.085]
    r = simulate(Constant(0.1), FastModel(quad1d), x0, dt=0.02, t_final=2.0, u_bar=quad1d.u_bar)
    ref = solve_ivp(lambda t, x: quad1d.f(x) + quad1d.g(x) * 0.1, (0, 2.0), x0, method="Radau", rtol=1e-12, atol=1e-13)
    assert r.x.shape == (101, 3) and r.u.shape == (100,) and r.compute_s.shape == (100,)
    assert np.allclose(r.t, np.arange(101) * 0.02)
    assert np.allclose(r.x[-1], ref.y[:, -1], rtol=1e-8, atol=1e-9)
    assert r.trace == {"seen": [1] * 100} and r.settings == {"u": 0.1}
    assert np.all(r.compute_s >= 0)


def test_zero_order_hold(quad1d):
    x0 = [0.0, 0.0, 0.1]
    r = simulate(Linear(0.0), FastModel(quad1d), x0, dt=0.1, t_final=0.2, u_bar=quad1d.u_bar)
    u0 = -0.5 * 0.1
    ref = solve_ivp(lambda t, x: quad1d.f(x) + quad1d.g(x) * u0, (0, 0.1), x0, method="Radau", rtol=1e-12, atol=1e-13)
    assert r.u[0] == u0 and np.allclose(r.x[1], ref.y[:, -1], rtol=1e-8, atol=1e-10)
    assert r.u[1] == -0.5 * r.x[1][2]


def test_flags(quad1d):
    fm = FastModel(quad1d)
    r = simulate(Constant(quad1d.u_bar * 1.0001), fm, [0, 0, 0], t_final=0.1, u_bar=quad1d.u_bar)
    assert not r.constraint_ok and not r.converged
    r = simulate(Constant(quad1d.u_bar), fm, [0, 0, 0], t_final=0.1, u_bar=quad1d.u_bar)
    assert r.constraint_ok  # the bound itself is allowed


def test_progress_callback(quad1d):
    seen = []
    simulate(Constant(0.0), FastModel(quad1d), [1, 0, 0], t_final=1.0, u_bar=1.0, progress=seen.append)
    assert seen == sorted(seen) and seen[-1] == 1.0 and 10 <= len(seen) <= 101


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"x0": [1.0, 2.0]}, "x0: expected 3 finite numbers"),
        ({"x0": [1.0, math.nan, 0.0]}, "x0: expected 3 finite numbers"),
        ({"dt": 0.0}, "dt: expected a positive number"),
        ({"t_final": 0.001}, "t_final: expected a number >= dt"),
    ],
)
def test_bad_arguments(quad1d, kw, match):
    args = {"x0": [0.0, 0.0, 0.0], "dt": 0.02, "t_final": 1.0}
    args.update(kw)
    with pytest.raises(InputError, match=match):
        simulate(Constant(0.0), FastModel(quad1d), args.pop("x0"), u_bar=1.0, **args)


def test_cases():
    assert case_state("quad1d", 1) == (-2.0, -0.5, 0.085)
    assert case_state("quad1d", 2) == (-10.0, -0.15, 0.0)
    with pytest.raises(InputError, match="--case 1: no such scenario for model 'aircraft'"):
        case_state("aircraft", 1)
    with pytest.raises(InputError, match="--controller: expected one of"):
        run("quad1d", "pid", case=1)
