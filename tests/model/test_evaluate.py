"""Evaluators of one tree: numpy, rigorous intervals (arb) and torch agree; domain checks."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from flint import arb
from hypothesis import given
from hypothesis import strategies as st

from verify.errors import DomainError, InputError
from verify.model import interval as iv
from verify.model.evaluate import ExprDomainError, eval_interval, eval_numpy, eval_torch
from verify.model.expr import parse
from verify.model.interval import Interval

from .expr_strategies import VARS, safe_trees

X = ("x", "y")


def P(text: str):
    return parse(text, X)


def box(**kw):
    return {k: Interval.of(*v) for k, v in kw.items()}


def enclosed(I: Interval, value: float, rel: float = 1e-12) -> bool:
    lo, hi = I.bounds()
    tol = rel * (1 + abs(value))
    return lo - tol <= value <= hi + tol


# ---- intervals: exactness and tightness -------------------------------------------------------
def test_constants_are_enclosed_exactly():
    I = eval_interval(P("0.3"), {})
    assert I.contains(Fraction(3, 10))
    assert not I.contains(Fraction(3, 10) + Fraction(1, 10**15))
    assert I.hi - I.lo < arb("1e-16")


def test_even_powers_and_squares_of_intervals_containing_zero():
    b = box(x=(-1, 2))
    assert eval_interval(P("x**2"), b).bounds() == (0.0, 4.0)
    assert eval_interval(P("x*x"), b).bounds() == (0.0, 4.0)
    assert eval_interval(P("x**3"), b).bounds() == (-1.0, 8.0)
    assert eval_interval(P("x*y"), box(x=(-1, 2), y=(-3, 1))).bounds() == (-6.0, 3.0)
    assert eval_interval(P("x**0"), b).bounds() == (1.0, 1.0)


def test_sin_cos_ranges_include_interior_extrema():
    lo, hi = eval_interval(P("cos(x)"), box(x=(-1, 1))).bounds()
    assert hi == 1.0 and abs(lo - math.cos(1)) < 1e-15
    lo, hi = eval_interval(P("sin(x)"), box(x=(1, 2))).bounds()
    assert hi == 1.0 and abs(lo - math.sin(1)) < 1e-15
    lo, hi = eval_interval(P("sin(x)"), box(x=(4, 5))).bounds()
    assert lo == -1.0
    assert eval_interval(P("cos(x)"), box(x=(0, 7))).bounds() == (-1.0, 1.0)


def test_monotone_functions_are_tight_at_domain_edges():
    assert eval_interval(P("asin(x)"), box(x=(-1, 1))).contains(Fraction(0))
    lo, hi = eval_interval(P("sqrt(x)"), box(x=(0, 4))).bounds()
    assert lo == 0.0 and hi == 2.0
    lo, hi = eval_interval(P("acos(x)"), box(x=(-1, 1))).bounds()
    assert lo == 0.0 and abs(hi - math.pi) < 1e-15


# ---- intervals: domain checks -------------------------------------------------------------------
@pytest.mark.parametrize(
    "text, b, match, certain",
    [
        ("sqrt(x)", (-0.1, 1), r"sqrt\(x\): sqrt of an interval reaching below 0", False),
        ("sqrt(x)", (-2, -1), "sqrt of an interval reaching below 0", True),
        ("asin(x)", (0.5, 1.5), r"asin\(x\): asin of an interval reaching outside \[-1, 1\]", False),
        ("acos(x)", (1.5, 2), "acos of an interval reaching outside", True),
        ("log(x)", (0, 1), "log of an interval reaching 0 or below", False),
        ("log(x)", (-2, -1), "log of an interval reaching 0 or below", True),
        ("1/x", (-1, 1), r"1 / x: division by an interval that may contain 0", False),
        ("1/(x - x)", (1, 1), "division by an interval that may contain 0", True),
        ("sec(x)", (1, 2), r"sec\(x\): sec where cos may vanish", False),
        ("tan(x)", (-2, -1), "tan where cos may vanish", False),
        ("exp(exp(x))", (1000, 1000), "non-finite enclosure", False),
    ],
)
def test_interval_domain_errors(text, b, match, certain):
    with pytest.raises(ExprDomainError, match=match) as info:
        eval_interval(P(text), box(x=b))
    assert isinstance(info.value, DomainError)
    assert info.value.certain is certain


def test_domain_error_names_the_subexpression():
    with pytest.raises(DomainError, match=r"asin\(x \+ y\)"):
        eval_interval(P("1 + 2*asin(x + y)"), box(x=(0, 1), y=(0, 0.5)))


def test_interval_inputs_are_checked():
    with pytest.raises(InputError, match="no value given for variable 'y'"):
        eval_interval(P("x + y"), box(x=(0, 1)))
    with pytest.raises(InputError, match="expected an Interval"):
        eval_interval(P("x"), {"x": arb(1)})  # type: ignore[dict-item]


def test_outward_float_bounds():
    I = Interval.point(Fraction(1, 3))
    lo, hi = I.bounds()
    assert lo < 1 / 3 < hi or (lo <= 1 / 3 <= hi and lo < hi)
    assert arb(lo) <= I.lo and arb(hi) >= I.hi
    assert iv.lower_float(arb(2)) == 2.0 == iv.upper_float(arb(2))


# ---- numpy ---------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "text, value, match",
    [
        ("sqrt(x)", -1.0, "argument outside the domain of sqrt"),
        ("asin(x)", 1.5, "argument outside the domain of asin"),
        ("acos(x)", -1.5, "argument outside the domain of acos"),
        ("log(x)", 0.0, "argument outside the domain of log"),
        ("1/x", 0.0, "division by zero"),
        ("exp(x)", 1000.0, "non-finite value"),
    ],
)
def test_numpy_domain_errors(text, value, match):
    xs = np.array([0.5, value, 0.25])
    with pytest.raises(ExprDomainError, match=match + r".*at point index \(1,\)"):
        eval_numpy(P(text), {"x": xs})
    out = eval_numpy(P(text), {"x": xs}, check=False)
    assert not np.isfinite(out[1])


def test_numpy_constant_and_broadcast():
    assert eval_numpy(P("2*0.3"), {}).shape == ()
    assert eval_numpy(P("x + y"), {"x": np.ones(3), "y": 2.0}).tolist() == [3.0, 3.0, 3.0]
    with pytest.raises(InputError, match="no value given for variable 'x'"):
        eval_numpy(P("x"), {})


# ---- agreement ----------------------------------------------------------------------------------
FORMULAS = [
    "0.2*(x + 0.3*y)/(10*sqrt(1 - ((y + 0.3*x)/10)**2)) + asin((y + 0.3*x)/10)",
    "(x*4500000*sec(y) + 4*(250000 + 8600000*y + 43500000*y**3))/42",
    "exp(sin(x)) * atan(y) - cos(x*y)**2 + tan(0.5*y) + log(2 + x) + acos(y/2)",
]


@pytest.mark.parametrize("text", FORMULAS)
def test_numpy_interval_torch_agree(text):
    import torch

    e = P(text)
    rng = np.random.default_rng(1)
    xs, ys = rng.uniform(-0.3, 0.3, 50), rng.uniform(-0.3, 0.3, 50)
    vals = eval_numpy(e, {"x": xs, "y": ys})
    for x, y, v in zip(xs, ys, vals):
        assert enclosed(eval_interval(e, box(x=(x, x), y=(y, y))), v)
    big = eval_interval(e, box(x=(-0.3, 0.3), y=(-0.3, 0.3)))
    assert all(enclosed(big, v, rel=0) for v in vals)
    t = eval_torch(e, {"x": torch.tensor(xs, dtype=torch.float64), "y": torch.tensor(ys, dtype=torch.float64)})
    np.testing.assert_allclose(t.numpy(), vals, rtol=1e-13, atol=1e-13)


def test_torch_is_differentiable_and_constant_is_0d():
    import torch

    x = torch.tensor([0.1, 0.2], dtype=torch.float64, requires_grad=True)
    out = eval_torch(P("asin(x) + sec(x)"), {"x": x})
    out.sum().backward()
    expected = 1 / np.sqrt(1 - x.detach().numpy() ** 2) + np.tan(x.detach().numpy()) / np.cos(x.detach().numpy())
    np.testing.assert_allclose(x.grad.numpy(), expected, rtol=1e-12)
    assert eval_torch(P("3"), {}).ndim == 0


@given(
    safe_trees(),
    st.lists(st.integers(-8, 8), min_size=2, max_size=2),
    st.lists(st.integers(1, 8), min_size=2, max_size=2),
)
def test_box_enclosure_contains_sampled_values(e, los, widths):
    lo = [k / 8 for k in los]
    hi = [a + w / 8 for a, w in zip(lo, widths)]
    b = {v: Interval.of(a, c) for v, a, c in zip(VARS, lo, hi)}
    I = eval_interval(e, b)
    rng = np.random.default_rng(2)
    pts = {v: np.concatenate([[a, c], rng.uniform(a, c, 30)]) for v, a, c in zip(VARS, lo, hi)}
    vals = np.broadcast_to(eval_numpy(e, pts), (32,))
    for v in vals:
        assert enclosed(I, float(v), rel=1e-9)
    # a point enclosure and the box enclosure share the true value
    p = eval_interval(e, {v: Interval.point(pts[v][5]) for v in VARS})
    assert not (p.hi < I.lo or p.lo > I.hi)
