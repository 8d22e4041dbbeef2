"""Hypothesis strategies for expression trees of the model grammar."""

from __future__ import annotations

from fractions import Fraction

from hypothesis import strategies as st

from verify.model.expr import (
    FUNCTIONS,
    Add,
    Call,
    Div,
    Expr,
    Mul,
    Neg,
    Num,
    Pow,
    Sub,
    Var,
)

VARS = ("x", "y")

decimals = st.builds(
    lambda k, e: Num(Fraction(k, 10**e)), st.integers(0, 2000), st.integers(0, 3)
)


def trees(functions: tuple[str, ...] = FUNCTIONS, max_leaves: int = 12) -> st.SearchStrategy[Expr]:
    """Arbitrary trees of the grammar (any structure: for printing/parsing round trips)."""
    leaves = st.one_of(decimals, st.sampled_from(VARS).map(Var))

    def extend(children: st.SearchStrategy[Expr]) -> st.SearchStrategy[Expr]:
        return st.one_of(
            st.builds(Neg, children),
            st.builds(Add, children, children),
            st.builds(Sub, children, children),
            st.builds(Mul, children, children),
            st.builds(Div, children, children),
            st.builds(Pow, children, st.integers(0, 4)),
            st.builds(Call, st.sampled_from(functions), children),
        )

    return st.recursive(leaves, extend, max_leaves=max_leaves)


def safe_trees(max_leaves: int = 10) -> st.SearchStrategy[Expr]:
    """Trees defined everywhere on bounded boxes: no division, only sin/cos/atan/exp of bounded
    arguments (exp applied to sin/cos/atan only), small powers."""
    leaves = st.one_of(decimals.map(lambda n: Num(n.value / 100)), st.sampled_from(VARS).map(Var))

    def extend(children: st.SearchStrategy[Expr]) -> st.SearchStrategy[Expr]:
        bounded = st.builds(Call, st.sampled_from(("sin", "cos", "atan")), children)
        return st.one_of(
            st.builds(Neg, children),
            st.builds(Add, children, children),
            st.builds(Sub, children, children),
            st.builds(Mul, children, children),
            st.builds(Pow, children, st.integers(0, 3)),
            bounded,
            bounded.map(lambda c: Call("exp", c)),
            st.builds(lambda c: Call("sqrt", Add(Num(Fraction(1, 10)), Mul(c, c))), children),
        )

    return st.recursive(leaves, extend, max_leaves=max_leaves)
