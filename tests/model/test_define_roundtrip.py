"""Round trip of :func:`verify.model.define.sympy_to_grammar`: a sympy expression printed in the model
grammar and read back by the model files' parser (:func:`verify.model.parse`) is the same function
(numerically at seeded random points, and symbolically when sympy reads the text back); what the
grammar cannot express is refused with the documented one-line :class:`~verify.errors.InputError`.
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Any

import numpy as np
import pytest

sp = pytest.importorskip("sympy")

from verify.errors import InputError
from verify.model import eval_numpy, parse, to_string
from verify.model.define import sympy_to_grammar
from verify.model.expr import (
    FUNCTIONS,
    Add,
    Call,
    Div,
    Mul,
    Neg,
    Num,
    Pow,
    Sub,
    Var,
    children,
)

x, y, z3, v = sp.symbols("x y z3 v")
R = sp.Rational
NAMES = ("x", "y", "z3", "v")
#: Every variable is drawn from this interval: inside the domain of every case below (asin, acos,
#: log, sqrt, and the denominators stay away from zero).
LOW, HIGH = 0.1, 0.9
POINTS = 7

#: (id, expression): every operator and function of the grammar, alone and nested.
CASES: list[tuple[str, Any]] = [
    # atoms, rationals and unary minus
    ("symbol", x),
    ("integer", sp.Integer(7)),
    ("zero", sp.Integer(0)),
    ("negative-integer", sp.Integer(-5)),
    ("rational", R(2, 7)),
    ("negative-rational", R(-1, 3)),
    ("neg-symbol", -x),
    ("rational-coefficient", R(1, 3) * x),
    ("negative-rational-coefficient", -R(5, 4) * y),
    ("rational-offset", x / 3 + R(2, 7)),
    # sums and differences
    ("sum", x + y + 2),
    ("difference-chain", x - y - 1),
    ("neg-first", -x + 2 * y),
    ("all-negative", -x - y),
    ("minus-product", x - 2 * x * y),
    ("minus-quotient", 1 - x / y),
    # products and quotients
    ("product", x * y * z3),
    ("quotient", x / y),
    ("quotient-of-sums", (x + y) / (1 + x * y)),
    ("quotient-of-products", 2 * x / (3 * y * z3)),
    ("nested-quotient", x / (y * (1 + x))),
    ("neg-product-with-sum", -2 * (x + y) * z3),
    # integer powers
    ("square", x**2),
    ("neg-square", -x**2),
    ("power-product", x**3 * y**2),
    ("power-of-sum", (x + y) ** 3),
    ("power-of-difference", (1 - x) ** 4),
    ("power-of-negative-sum", (-x - 1) ** 2),
    ("inverse-square", x**-2),
    ("inverse-power-of-sum", (x + 1) ** -3),
    ("power-over-power", x**2 / y**3),
    ("power-of-call", sp.sin(x) ** 2),
    ("power-of-power-sum", (x**2 + 1) ** 2),
    # rational exponents in the grammar: 1/2 and -1/2
    ("sqrt", sp.sqrt(x)),
    ("inverse-sqrt", 1 / sp.sqrt(x)),
    ("quotient-by-sqrt", x / sp.sqrt(1 + y)),
    ("sqrt-of-sum", sp.sqrt(x**2 + y**2)),
    ("sqrt-of-rational", sp.sqrt(R(1, 2)) * x),
    ("sqrt-2", sp.sqrt(2) + x),
    ("sqrt-squared-power", sp.sqrt(x + y) ** 2),
    # every function
    ("sin", sp.sin(x)),
    ("cos", sp.cos(2 * x - y)),
    ("tan", sp.tan(x / 2)),
    ("asin", sp.asin(x - y / 2)),
    ("acos", sp.acos(x * y)),
    ("atan", sp.atan(x / y)),
    ("exp", sp.exp(-(x**2))),
    ("log", sp.log(1 + x)),
    ("sec", sp.sec(x - y)),
    ("log-of-constant", sp.log(2) * x),
    ("exp-of-constant", sp.exp(2) * x),
    # nested calls
    ("exp-sin-cos", sp.exp(sp.sin(x) * sp.cos(y))),
    ("softplus", sp.log(1 + sp.exp(-x))),
    ("atan-sqrt", sp.atan(sp.sqrt(x) / (1 + y**2))),
    ("sec-tan", sp.sec(x - y) * sp.tan(x / 2)),
    ("sin-cos-tan", sp.sin(sp.cos(sp.tan(x)))),
    ("asin-of-quotient", sp.asin(x / (1 + y))),
    ("neg-call-sum", -sp.sin(x) - sp.cos(y) + R(1, 10)),
    # a flat map of the shape of quad1d's phi_u
    ("quad1d-phi_u", R(1, 5) * (v + R(3, 10) * z3) / (10 * sp.sqrt(1 - ((z3 + R(3, 10) * x) / 10) ** 2))
     + sp.asin((z3 + R(3, 10) * x) / 10)),
]

#: (id, expression, text the message must contain): refused, each with its own reason.
REFUSED: list[tuple[str, Any, str]] = [
    ("Abs", sp.Abs(x - y), "unsupported sympy function Abs"),
    ("Heaviside", sp.Heaviside(x), "unsupported sympy function Heaviside"),
    ("Piecewise", sp.Piecewise((x, x > 0), (0, True)), "unsupported sympy function Piecewise"),
    ("undefined-function", sp.Function("f")(x), "unsupported sympy object f 'f(x)'"),
    ("sinh", sp.sinh(x), "unsupported sympy function sinh"),
    ("cot", sp.cot(x), "unsupported sympy function cot"),
    ("atan2", sp.atan2(y, x), "unsupported sympy function atan2"),
    ("Max", sp.Max(x, y), "unsupported sympy object Max"),
    ("relational", sp.Lt(x, y), "unsupported sympy object StrictLessThan"),
    ("pi", sp.pi * x, "pi is not an exact rational"),
    ("E", sp.E + x, "E is not an exact rational"),
    ("imaginary", sp.I * x, "I is not an exact rational"),
    ("infinity", x + sp.oo, "oo is not an exact rational"),
    ("float", sp.Float("0.1") * x, "the float 0.1"),
    ("float-alone", sp.Float("2.5"), "the float 2.5"),
    ("cube-root", x ** R(1, 3), "exponent 1/3"),
    ("three-halves", x ** R(3, 2), "exponent 3/2"),
    ("symbolic-exponent", x**y, "exponent y"),
    ("keyword-symbol", sp.Symbol("lambda") + x, "symbol 'lambda' is not a valid name"),
    ("function-name-symbol", sp.Symbol("sin") * x, "symbol 'sin' is not a valid name"),
]


def _points(seed: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {name: rng.uniform(LOW, HIGH, size=POINTS) for name in NAMES}


def _reference(expr: Any, env: dict[str, np.ndarray], i: int) -> float:
    """``expr`` at point ``i`` with sympy at 40 digits, the point's floats taken as exact rationals."""
    subs = {sp.Symbol(n): sp.Rational(Fraction(float(env[n][i]))) for n in NAMES}
    return float(sp.N(expr.subs(subs), 40))


@pytest.mark.parametrize("expr", [c[1] for c in CASES], ids=[c[0] for c in CASES])
def test_printed_expression_round_trips(expr: Any) -> None:
    text = sympy_to_grammar(expr, where="maps.phi_u")
    assert isinstance(text, str) and "\n" not in text
    tree = parse(text, NAMES, where="maps.phi_u")  # the model files' parser: the grammar accepts it
    assert parse(to_string(tree), NAMES) == tree  # a well-formed tree of the grammar
    # the same function, at seeded random points
    for seed in (0, 1):
        env = _points(seed)
        values = np.broadcast_to(eval_numpy(tree, env), (POINTS,))
        for i in range(POINTS):
            ref = _reference(expr, env, i)
            assert math.isclose(float(values[i]), ref, rel_tol=1e-12, abs_tol=0.0), (text, i, values[i], ref)
    # and symbolically: sympy reads the grammar text back as the same expression
    back = sp.sympify(text, locals={n: sp.Symbol(n) for n in NAMES} | {"sec": sp.sec})
    assert back == expr or sp.simplify(back - expr) == 0, (text, back)


def test_the_cases_cover_the_grammar() -> None:
    """Every function and node kind of the grammar occurs in some case (the list cannot silently shrink)."""
    used: set[str] = set()
    kinds: set[type] = set()
    for _, expr in CASES:
        _walk(parse(sympy_to_grammar(expr), NAMES), used, kinds)
    assert used == set(FUNCTIONS)
    assert kinds >= {Num, Var, Neg, Add, Sub, Mul, Div, Pow, Call}


def _walk(tree: Any, used: set[str], kinds: set[type]) -> None:
    kinds.add(type(tree))
    if isinstance(tree, Call):
        used.add(tree.func)
    for c in children(tree):
        _walk(c, used, kinds)


@pytest.mark.parametrize(("expr", "needle"), [(c[1], c[2]) for c in REFUSED], ids=[c[0] for c in REFUSED])
def test_inexpressible_is_refused_in_one_line(expr: Any, needle: str) -> None:
    with pytest.raises(InputError) as exc:
        sympy_to_grammar(expr, where="maps.phi_u")
    msg = str(exc.value)
    assert msg.startswith("maps.phi_u: ") and needle in msg, msg
    assert "\n" not in msg
    assert f"(in {sp.sstr(expr)!r})" in msg  # names the whole expression it came from


@pytest.mark.parametrize("value", ["x + 1", 1.5, None, [x]], ids=["str", "float", "none", "list"])
def test_not_sympy_is_refused(value: Any) -> None:
    with pytest.raises(InputError, match=r"^maps\.phi_u: expected a sympy expression, found \w+$"):
        sympy_to_grammar(value, where="maps.phi_u")
