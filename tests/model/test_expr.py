"""The expression grammar: parsing (exactness, rejections), printing round trips, calculus."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from verify.errors import InputError
from verify.model.evaluate import eval_numpy
from verify.model.expr import (
    Add,
    Call,
    Div,
    Mul,
    Neg,
    Num,
    Pow,
    Sub,
    Var,
    decimal_string,
    diff,
    eval_exact,
    free_vars,
    inline_definitions,
    num,
    parse,
    substitute,
    to_string,
)

from .expr_strategies import VARS, safe_trees, trees

NAMES = ("x", "y", "gamma")


def P(text: str):
    return parse(text, NAMES, where="test.toml: field")


# ---- parsing ------------------------------------------------------------------------------------
def test_literals_are_exact_decimals():
    assert P("0.3") == Num(Fraction(3, 10))
    assert P("2.5e5") == Num(Fraction(250000))
    assert P("1E-3") == Num(Fraction(1, 1000))
    assert P(".5") == Num(Fraction(1, 2))
    assert P("4.35e7") == Num(Fraction(43500000))


def test_structure_and_precedence():
    assert P("-x**2") == Neg(Pow(Var("x"), 2))
    assert P("x - y - 1") == Sub(Sub(Var("x"), Var("y")), Num(Fraction(1)))
    assert P("x/y/2") == Div(Div(Var("x"), Var("y")), Num(Fraction(2)))
    assert P("x + y*gamma") == Add(Var("x"), Mul(Var("y"), Var("gamma")))
    assert P("sec(x)") == Call("sec", Var("x"))
    assert P("(x)**(2)") == Pow(Var("x"), 2)


@pytest.mark.parametrize(
    "text, match",
    [
        ("x +", "cannot parse"),
        ("", "empty expression"),
        ("x % 2", "operator '%'"),
        ("x // 2", "operator '//'"),
        ("x @ y", "operator '@'"),
        ("+x", r"unary operator '\+'"),
        ("not x", "unary operator"),
        ("x < y", "construct \\(Compare\\) 'x < y'"),
        ("x if y else 1", "construct"),
        ("x[0]", "construct"),
        ("x.real", "construct"),
        ("'a'", "constant"),
        ("True", "constant"),
        ("1j", "constant '1j'"),
        ("0x10", "numeric literal '0x10'"),
        ("1_000", "numeric literal '1_000'"),
        ("x**y", "exponent must be a non-negative integer literal, found 'y'"),
        ("x**-1", "exponent must be a non-negative integer literal, found '-1'"),
        ("x**0.5", "exponent must be a non-negative integer literal, found '0.5'"),
        ("x**2.0", "exponent must be a non-negative integer literal"),
        ("foo(x)", "function 'foo'"),
        ("sin(x, y)", "sin takes exactly one argument"),
        ("sin()", "sin takes exactly one argument"),
        ("sin(x=1)", "sin takes exactly one argument"),
        ("sin", "function 'sin' used without an argument"),
        ("z", "unknown name 'z'"),
        ("__import__('os')", "function '__import__'"),
        ("lambda: 1", "construct"),
        ("1e400", "too large"),
        ("(x).__class__", "construct"),
    ],
)
def test_rejections_name_field_and_token(text, match):
    with pytest.raises(InputError, match=match) as info:
        P(text)
    assert str(info.value).startswith("test.toml: field: ")
    assert "\n" not in str(info.value)


def test_non_string_rejected():
    with pytest.raises(InputError, match="expected an expression string, found float"):
        parse(0.3, NAMES, where="f")  # type: ignore[arg-type]


# ---- printing -----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "text",
    [
        "x - (y - 1)",
        "x / (y * 2)",
        "(x + y) * gamma",
        "-(x + y)",
        "(-x)**2",
        "-x**2",
        "x * -y",
        "x - -y",
        "(x**2)**3",
        "--x",
        "sqrt(1 - ((x + 0.3 * y) / 10)**2)",
        "0.000001 + 123456789.25",
    ],
)
def test_round_trip_examples(text):
    e = P(text)
    assert P(to_string(e)) == e


@given(trees())
def test_round_trip_random(e):
    s = to_string(e)
    assert parse(s, VARS) == e
    assert to_string(parse(s, VARS)) == s


def test_decimal_string_and_num():
    assert decimal_string(Fraction(3, 10)) == "0.3"
    assert decimal_string(Fraction(-1, 8)) == "-0.125"
    assert decimal_string(Fraction(250000)) == "250000"
    assert num(Fraction(-3, 10)) == Neg(Num(Fraction(3, 10)))
    assert num(Fraction(1, 3)) == Div(Num(Fraction(1)), Num(Fraction(3)))
    with pytest.raises(ValueError, match="terminating"):
        Num(Fraction(1, 3))
    with pytest.raises(ValueError, match="non-negative"):
        Num(Fraction(-1))
    with pytest.raises(ValueError, match="terminating decimal"):
        decimal_string(Fraction(1, 3))


# ---- structure ----------------------------------------------------------------------------------
def test_free_vars_and_substitute():
    e = P("x*gamma + sin(y)")
    assert free_vars(e) == {"x", "y", "gamma"}
    s = substitute(e, {"gamma": num(Fraction(3, 10))})
    assert s == P("x*0.3 + sin(y)")
    assert substitute(e, {}) is e


def test_inline_definitions_and_cycles():
    defs = {"a": parse("b + 1", ("b", "c", "x")), "b": parse("2*x", ("b", "c", "x")), "c": parse("a*b", ("a", "b", "x"))}
    out = inline_definitions(defs)
    assert out["a"] == parse("2*x + 1", ("x",))
    assert out["c"] == parse("(2*x + 1)*(2*x)", ("x",))
    with pytest.raises(InputError, match=r"defs: cyclic definitions a -> b -> a"):
        inline_definitions({"a": parse("b", ("b",)), "b": parse("a + 1", ("a",))}, where="defs")
    with pytest.raises(InputError, match="cyclic definitions a -> a"):
        inline_definitions({"a": parse("a", ("a",))})


def test_exact_evaluation():
    assert eval_exact(P("(x + 0.3)/3 - y**2"), {"x": Fraction(1), "y": Fraction(1, 2)}) == Fraction(13, 30) - Fraction(1, 4)
    with pytest.raises(InputError, match="no exact rational value"):
        eval_exact(P("sin(x)"), {"x": Fraction(0)})
    with pytest.raises(InputError, match="division by zero"):
        eval_exact(P("1/(x - x)"), {"x": Fraction(1)})
    with pytest.raises(InputError, match="no exact value for 'x'"):
        eval_exact(P("x"))


# ---- differentiation ----------------------------------------------------------------------------
def test_simplification_folds_zero_and_one():
    assert diff(P("x"), "x") == Num(Fraction(1))
    assert diff(P("y*gamma"), "x") == Num(Fraction(0))
    assert diff(P("3*x"), "x") == Num(Fraction(3))
    assert diff(P("x**2"), "x") == P("2*x")
    assert diff(P("x/10"), "x") == Num(Fraction(1, 10))
    assert diff(P("x/3"), "x") == P("1/3")


@pytest.mark.parametrize("func", ["sin", "cos", "tan", "asin", "acos", "atan", "sqrt", "exp", "log", "sec"])
def test_derivative_of_each_function_matches_finite_differences(func):
    e = parse(f"{func}(0.5*x + 0.1*x**3)", ("x",))
    d = diff(e, "x")
    xs = np.linspace(0.1, 0.9, 9)
    h = 1e-6
    fd = (eval_numpy(e, {"x": xs + h}) - eval_numpy(e, {"x": xs - h})) / (2 * h)
    np.testing.assert_allclose(eval_numpy(d, {"x": xs}), fd, rtol=1e-6, atol=1e-8)


@given(safe_trees(), st.sampled_from(VARS))
def test_derivative_matches_finite_differences_random(e, var):
    d = diff(e, var)
    assert parse(to_string(d), VARS) == d
    rng = np.random.default_rng(0)
    pts = {v: rng.uniform(-1, 1, 5) for v in VARS}
    h = 1e-6
    plus = dict(pts)
    minus = dict(pts)
    plus[var] = pts[var] + h
    minus[var] = pts[var] - h
    fd = (np.broadcast_to(eval_numpy(e, plus), (5,)) - np.broadcast_to(eval_numpy(e, minus), (5,))) / (2 * h)
    val = np.broadcast_to(eval_numpy(d, pts), (5,))
    scale = 1 + np.abs(np.broadcast_to(eval_numpy(e, pts), (5,))) + np.abs(val)
    assert np.all(np.abs(val - fd) <= 1e-4 * scale)
