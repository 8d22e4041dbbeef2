"""Generated scalar code and casadi graphs agree with the reference numpy evaluator."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from verify.control.codegen import scalar_function, to_casadi
from verify.control.base import FastModel
from verify.errors import DomainError
from verify.model import parse

states = st.tuples(st.floats(-5, 5), st.floats(-3, 3), st.floats(-1.2, 1.2))


@pytest.fixture(scope="module")
def fast(quad1d):
    return FastModel(quad1d)


@settings(max_examples=50, deadline=None)
@given(x=states, u=st.floats(-0.2, 0.2))
def test_maps_agree_with_numpy(quad1d, x, u):
    fm = FastModel(quad1d)
    X = np.array(x)
    np.testing.assert_allclose(fm.phi_x_inv(*x), quad1d.phi_x_inv(X), rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(fm.f(*x), quad1d.f(X), rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(fm.g(*x), quad1d.g(X), rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(fm.rhs(u, *x), quad1d.f(X) + quad1d.g(X) * u, rtol=1e-14, atol=1e-14)
    z = quad1d.phi_x_inv(X)
    np.testing.assert_allclose(fm.phi_x(*z), quad1d.phi_x(z), rtol=1e-12, atol=1e-12)


@settings(max_examples=50, deadline=None)
@given(z=st.tuples(st.floats(-5, 5), st.floats(-3, 3), st.floats(-2, 2)), v=st.floats(-2, 2))
def test_phi_u_agrees_with_numpy_and_casadi(quad1d, z, v):
    ca = pytest.importorskip("casadi")

    fm = FastModel(quad1d)
    ref = float(quad1d.phi_u(np.array(z), v))
    assert fm.phi_u(*z, v) == pytest.approx(ref, rel=1e-14, abs=1e-15)
    zs, vs = ca.SX.sym("z", 3), ca.SX.sym("v")
    env = {nm: zs[i] for i, nm in enumerate(quad1d.flat_names)}
    env["v"] = vs
    fn = ca.Function("phi", [zs, vs], [to_casadi(quad1d.phi_u_expr, env)])
    assert float(fn(z, v)) == pytest.approx(ref, rel=1e-13, abs=1e-15)


def test_common_subexpressions_are_emitted_once():
    e = parse("sin(x)*sin(x) + sin(x)", ["x"])
    fn = scalar_function("f", [e], ["x"])
    assert fn.__source__.count("sin(") == 1
    assert fn(0.3)[0] == pytest.approx(math.sin(0.3) ** 2 + math.sin(0.3))


def test_every_function_of_the_grammar():
    names = ["sin", "cos", "tan", "asin", "acos", "atan", "sqrt", "exp", "log", "sec"]
    for name in names:
        e = parse(f"{name}(x) + x**3 - x**0", ["x"])
        ref = (lambda a: 1 / math.cos(a)) if name == "sec" else getattr(math, name)
        fn = scalar_function("f", [e], ["x"])
        assert fn(0.4)[0] == pytest.approx(ref(0.4) + 0.4**3 - 1.0, rel=1e-15)


def test_out_of_domain_is_a_domain_error(fast):
    # x3 = pi/2 makes nu = 1 on the way back: phi_u divides by sqrt(1 - nu^2) = 0
    with pytest.raises(DomainError, match="undefined"):
        fast.guard(fast.phi_u, 0.0, 0.0, 10.0, 0.0, what="phi_u")
    with pytest.raises(DomainError, match="phi_u undefined"):
        fast.guard(fast.phi_u, 0.0, 0.0, 20.0, 0.0, what="phi_u")
