"""One expression tree, evaluated three ways: numpy floats, rigorous intervals, torch tensors.

* :func:`eval_numpy` -- vectorised doubles over arrays of points (round to nearest, not rigorous).
* :func:`eval_interval` -- rigorous enclosure over a box with :mod:`verify.model.interval`
  (python-flint ``arb`` with outward rounding). Domain checks: ``sqrt`` of an interval reaching
  below 0, ``asin``/``acos`` outside [-1, 1], ``log`` of an interval reaching 0 or below, division by
  an interval containing 0, ``tan``/``sec`` where ``cos`` may vanish, and any non-finite result raise
  :class:`ExprDomainError` naming the subexpression; no non-finite value is ever returned.
* :func:`eval_torch` -- torch tensors for training (torch is imported lazily, only here).

All three are tables of per-node operations for the one walk :func:`verify.model.expr.fold`
(which memoises by node identity within one call, so shared subtrees -- an inlined definition used
twice -- are evaluated once); :func:`arithmetic_ops` is the table shared by every backend whose
values take Python's operators (numpy, torch, casadi).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from flint import ctx

from verify.errors import DomainError, InputError
from verify.model import interval as iv
from verify.model.expr import FUNCTIONS, Add, Call, Div, Expr, Mul, Neg, Num, Pow, Sub, Var, fold, short
from verify.model.interval import Interval

if TYPE_CHECKING:  # pragma: no cover
    import torch

logger = logging.getLogger(__name__)


class ExprDomainError(DomainError):
    """An expression is (possibly) undefined at the point or box where it was evaluated.

    Attributes
    ----------
    subexpression
        The offending subexpression, printed in the grammar.
    certain
        True when the subexpression is undefined at *every* point of the box (its argument lies
        entirely outside the domain); False when it may merely be undefined somewhere.
    """

    def __init__(self, message: str, *, subexpression: str = "", certain: bool = False) -> None:
        super().__init__(message)
        self.subexpression = subexpression
        self.certain = certain


def _missing(name: str) -> InputError:
    return InputError(f"no value given for variable '{name}'")


def function_table(ns: Any, *, one: float = 1.0, **names: str) -> dict[str, Callable[[Any], Any]]:
    """The grammar's functions taken from a numeric namespace (numpy, torch, casadi, math).

    Parameters
    ----------
    ns
        A module whose attributes are the functions (``ns.sin``, ``ns.sqrt``, ...).
    one
        The numerator of ``sec(a) = one / ns.cos(a)``.
    **names
        Grammar name -> attribute name where they differ (numpy: ``asin="arcsin"``).

    Returns
    -------
    dict
        Every name of :data:`~verify.model.expr.FUNCTIONS` -> its function.
    """
    table: dict[str, Callable[[Any], Any]] = {f: getattr(ns, names.get(f, f)) for f in FUNCTIONS if f != "sec"}
    table["sec"] = lambda a: one / ns.cos(a)
    return table


def arithmetic_ops(num: Callable[[Num], Any], var: Callable[[Var], Any],
                   funcs: Mapping[str, Callable[[Any], Any]]) -> dict[type, Callable[..., Any]]:
    """The :func:`~verify.model.expr.fold` table of a backend whose values take Python's operators.

    Parameters
    ----------
    num, var
        The value of a :class:`~verify.model.expr.Num` and of a :class:`~verify.model.expr.Var` node.
    funcs
        Function name -> function (see :func:`function_table`).

    Returns
    -------
    dict
        Node type -> operation: ``-a``, ``a + b``, ``a - b``, ``a * b``, ``a / b``, ``a ** k``,
        ``funcs[name](a)``; callers override single entries (domain checks, ``a ** 0``).
    """
    return {
        Num: num,
        Var: var,
        Neg: lambda x, a: -a,
        Add: lambda x, a, b: a + b,
        Sub: lambda x, a, b: a - b,
        Mul: lambda x, a, b: a * b,
        Div: lambda x, a, b: a / b,
        Pow: lambda x, a: a**x.exponent,
        Call: lambda x, a: funcs[x.func](a),
    }


def _lookup(env: Mapping[str, Any]) -> Callable[[Var], Any]:
    def var(x: Var) -> Any:
        if x.name not in env:
            raise _missing(x.name)
        return env[x.name]

    return var


# --------------------------------------------------------------------------------------------
# numpy
# --------------------------------------------------------------------------------------------
_NP_FUNCS: dict[str, Callable[[np.ndarray], np.ndarray]] = function_table(np, asin="arcsin", acos="arccos")


def _np_domain_violation(func: str, a: np.ndarray) -> np.ndarray:
    if func == "sqrt":
        return a < 0
    if func in ("asin", "acos"):
        return np.abs(a) > 1
    if func == "log":
        return a <= 0
    if func in ("tan", "sec"):
        return np.cos(a) == 0
    return np.zeros(np.shape(a), dtype=bool)


def eval_numpy(e: Expr, env: Mapping[str, Any], *, check: bool = True) -> np.ndarray:
    """Evaluate ``e`` with numpy, variables given as arrays (broadcast together) or scalars.

    Parameters
    ----------
    e
        The expression.
    env
        Variable name -> value (array or float).
    check
        If True (default), raise :class:`ExprDomainError` at the first subexpression that is out of
        its domain or non-finite at some point, naming the subexpression and the index of the point.
        If False, such points give ``nan``/``inf`` silently.

    Returns
    -------
    numpy.ndarray
        The values, with the broadcast shape of the variables used (a 0-d array for a constant).
    """
    def fail(x: Expr, what: str, bad: np.ndarray, arg: np.ndarray) -> ExprDomainError:
        idx = np.unravel_index(int(np.argmax(bad)), np.shape(bad)) if np.ndim(bad) else ()
        val = np.asarray(arg)[idx] if np.ndim(arg) else arg
        where = f" at point index {tuple(int(i) for i in idx)}" if idx else ""
        return ExprDomainError(
            f"{short(x)}: {what} (value {float(val)!r}){where}", subexpression=short(x), certain=True
        )

    lookup = _lookup(env)
    ops = arithmetic_ops(lambda x: np.asarray(float(x.value)), lambda x: np.asarray(lookup(x), dtype=float), _NP_FUNCS)
    after: Callable[[Expr, np.ndarray], None] | None = None
    if check:
        def div(x: Div, a: np.ndarray, b: np.ndarray) -> np.ndarray:
            if np.any(b == 0):
                raise fail(x, "division by zero", b == 0, b)
            return a / b

        def call(x: Call, a: np.ndarray) -> np.ndarray:
            bad = _np_domain_violation(x.func, a)
            if np.any(bad):
                raise fail(x, f"argument outside the domain of {x.func}", bad, a)
            return _NP_FUNCS[x.func](a)

        def finite(x: Expr, out: np.ndarray) -> None:
            if not np.all(np.isfinite(out)):
                bad = ~np.isfinite(out)
                raise fail(x, "non-finite value", bad, out)

        ops.update({Div: div, Call: call})
        after = finite

    with np.errstate(all="ignore"):
        return fold(e, ops, after=after)


# --------------------------------------------------------------------------------------------
# rigorous intervals (arb)
# --------------------------------------------------------------------------------------------
def eval_interval(e: Expr, env: Mapping[str, Interval]) -> Interval:
    """Rigorous enclosure of ``e`` over the box ``env`` (variable name -> :class:`Interval`).

    Raises
    ------
    ExprDomainError
        If some subexpression may be undefined on the box (see the module docstring), or its
        enclosure is not finite. ``certain`` is set when it is undefined on the whole box.
    """
    def fail(x: Expr, what: str, arg: Interval, certain: bool) -> ExprDomainError:
        return ExprDomainError(
            f"{short(x)}: {what} (enclosure {arg!r})", subexpression=short(x), certain=certain
        )

    def var(x: Var) -> Interval:
        out = lookup(x)
        if not isinstance(out, Interval):
            raise InputError(f"variable '{x.name}': expected an Interval, found {type(out).__name__}")
        return out

    def div(x: Div, a: Interval, b: Interval) -> Interval:
        if b.contains_zero():
            exact_zero = bool(b.lo == 0 and b.hi == 0)
            raise fail(x, "division by an interval that may contain 0", b, exact_zero)
        return iv.div(a, b)

    def finite(x: Expr, out: Interval) -> None:
        if not out.is_finite():
            raise fail(x, "non-finite enclosure", out, False)

    lookup = _lookup(env)
    ops: dict[type, Callable[..., Interval]] = {
        Num: lambda x: iv.constant(x.value, ctx.prec),
        Var: var,
        Neg: lambda x, a: iv.neg(a),
        Add: lambda x, a, b: iv.add(a, b),
        Sub: lambda x, a, b: iv.sub(a, b),
        Mul: lambda x, a, b: iv.pow_int(a, 2) if x.left == x.right else iv.mul(a, b),
        Div: div,
        Pow: lambda x, a: iv.pow_int(a, x.exponent),
        Call: lambda x, a: _call_interval(x, a, fail),
    }
    return fold(e, ops, after=finite)


def _call_interval(x: Call, a: Interval, fail: Callable[[Expr, str, Interval, bool], ExprDomainError]) -> Interval:
    f = x.func
    if f == "sqrt":
        if a.lo < 0:
            raise fail(x, "sqrt of an interval reaching below 0", a, bool(a.hi < 0))
        return iv.monotone("sqrt", a)
    if f == "log":
        if not a.lo > 0:
            raise fail(x, "log of an interval reaching 0 or below", a, bool(a.hi <= 0))
        return iv.monotone("log", a)
    if f in ("asin", "acos"):
        if a.lo < -1 or a.hi > 1:
            raise fail(x, f"{f} of an interval reaching outside [-1, 1]", a, bool(a.lo > 1 or a.hi < -1))
        return iv.monotone(f, a)
    if f in ("exp", "atan"):
        return iv.monotone(f, a)
    if f == "sin":
        return iv.sin(a)
    if f == "cos":
        return iv.cos(a)
    if f in ("tan", "sec"):
        c = iv.cos(a)
        if c.contains_zero():
            raise fail(x, f"{f} where cos may vanish", a, False)
        return iv.monotone("tan", a) if f == "tan" else iv.inv(c)
    raise ValueError(f"unknown function {f!r}")  # pragma: no cover - Call validates func


# --------------------------------------------------------------------------------------------
# torch
# --------------------------------------------------------------------------------------------
def eval_torch(e: Expr, env: Mapping[str, torch.Tensor]) -> torch.Tensor:
    """Evaluate ``e`` on torch tensors (differentiable; no domain checks: out-of-domain gives nan).

    A constant expression gives a 0-d tensor; torch is imported here, not at module import.
    """
    import torch

    ref = next(iter(env.values()), None)
    dtype = ref.dtype if ref is not None else torch.float64
    device = ref.device if ref is not None else None
    ops = arithmetic_ops(lambda x: torch.tensor(float(x.value), dtype=dtype, device=device), _lookup(env),
                         function_table(torch))
    return fold(e, ops)
