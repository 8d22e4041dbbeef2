"""One expression tree, evaluated three ways: numpy floats, rigorous intervals, torch tensors.

* :func:`eval_numpy` -- vectorised doubles over arrays of points (round to nearest, not rigorous).
* :func:`eval_interval` -- rigorous enclosure over a box with :mod:`verify.model.interval`
  (python-flint ``arb`` with outward rounding). Domain checks: ``sqrt`` of an interval reaching
  below 0, ``asin``/``acos`` outside [-1, 1], ``log`` of an interval reaching 0 or below, division by
  an interval containing 0, ``tan``/``sec`` where ``cos`` may vanish, and any non-finite result raise
  :class:`ExprDomainError` naming the subexpression; no non-finite value is ever returned.
* :func:`eval_torch` -- torch tensors for training (torch is imported lazily, only here).

Every evaluator memoises by node identity within one call, so shared subtrees (an inlined
definition used twice) are evaluated once.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from flint import ctx

from verify.errors import DomainError, InputError
from verify.model import interval as iv
from verify.model.expr import Add, Call, Div, Expr, Mul, Neg, Num, Pow, Sub, Var, short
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


# --------------------------------------------------------------------------------------------
# numpy
# --------------------------------------------------------------------------------------------
_NP_FUNCS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "sin": np.sin,
    "cos": np.cos,
    "tan": np.tan,
    "asin": np.arcsin,
    "acos": np.arccos,
    "atan": np.arctan,
    "sqrt": np.sqrt,
    "exp": np.exp,
    "log": np.log,
    "sec": lambda x: 1.0 / np.cos(x),
}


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
    memo: dict[int, np.ndarray] = {}

    def fail(x: Expr, what: str, bad: np.ndarray, arg: np.ndarray) -> ExprDomainError:
        idx = np.unravel_index(int(np.argmax(bad)), np.shape(bad)) if np.ndim(bad) else ()
        val = np.asarray(arg)[idx] if np.ndim(arg) else arg
        where = f" at point index {tuple(int(i) for i in idx)}" if idx else ""
        return ExprDomainError(
            f"{short(x)}: {what} (value {float(val)!r}){where}", subexpression=short(x), certain=True
        )

    def go(x: Expr) -> np.ndarray:
        key = id(x)
        if key in memo:
            return memo[key]
        out: np.ndarray
        if isinstance(x, Num):
            out = np.asarray(float(x.value))
        elif isinstance(x, Var):
            if x.name not in env:
                raise _missing(x.name)
            out = np.asarray(env[x.name], dtype=float)
        elif isinstance(x, Neg):
            out = -go(x.arg)
        elif isinstance(x, Add):
            out = go(x.left) + go(x.right)
        elif isinstance(x, Sub):
            out = go(x.left) - go(x.right)
        elif isinstance(x, Mul):
            out = go(x.left) * go(x.right)
        elif isinstance(x, Div):
            a, b = go(x.left), go(x.right)
            if check and np.any(b == 0):
                raise fail(x, "division by zero", b == 0, b)
            out = a / b
        elif isinstance(x, Pow):
            out = go(x.base) ** x.exponent
        elif isinstance(x, Call):
            a = go(x.arg)
            if check:
                bad = _np_domain_violation(x.func, a)
                if np.any(bad):
                    raise fail(x, f"argument outside the domain of {x.func}", bad, a)
            out = _NP_FUNCS[x.func](a)
        else:
            raise TypeError(f"not an expression: {x!r}")
        if check and not np.all(np.isfinite(out)):
            bad = ~np.isfinite(out)
            raise fail(x, "non-finite value", bad, out)
        memo[key] = out
        return out

    with np.errstate(all="ignore"):
        return go(e)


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
    memo: dict[int, Interval] = {}

    def fail(x: Expr, what: str, arg: Interval, certain: bool) -> ExprDomainError:
        return ExprDomainError(
            f"{short(x)}: {what} (enclosure {arg!r})", subexpression=short(x), certain=certain
        )

    def go(x: Expr) -> Interval:
        key = id(x)
        if key in memo:
            return memo[key]
        out: Interval
        if isinstance(x, Num):
            out = iv.constant(x.value, ctx.prec)
        elif isinstance(x, Var):
            if x.name not in env:
                raise _missing(x.name)
            out = env[x.name]
            if not isinstance(out, Interval):
                raise InputError(f"variable '{x.name}': expected an Interval, found {type(out).__name__}")
        elif isinstance(x, Neg):
            out = iv.neg(go(x.arg))
        elif isinstance(x, Add):
            out = iv.add(go(x.left), go(x.right))
        elif isinstance(x, Sub):
            out = iv.sub(go(x.left), go(x.right))
        elif isinstance(x, Mul):
            a = go(x.left)
            out = iv.pow_int(a, 2) if x.left == x.right else iv.mul(a, go(x.right))
        elif isinstance(x, Div):
            a, b = go(x.left), go(x.right)
            if b.contains_zero():
                exact_zero = bool(b.lo == 0 and b.hi == 0)
                raise fail(x, "division by an interval that may contain 0", b, exact_zero)
            out = iv.div(a, b)
        elif isinstance(x, Pow):
            out = iv.pow_int(go(x.base), x.exponent)
        elif isinstance(x, Call):
            out = _call_interval(x, go(x.arg), fail)
        else:
            raise TypeError(f"not an expression: {x!r}")
        if not out.is_finite():
            raise fail(x, "non-finite enclosure", out, False)
        memo[key] = out
        return out

    return go(e)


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

    funcs: dict[str, Callable[[torch.Tensor], torch.Tensor]] = {
        "sin": torch.sin,
        "cos": torch.cos,
        "tan": torch.tan,
        "asin": torch.asin,
        "acos": torch.acos,
        "atan": torch.atan,
        "sqrt": torch.sqrt,
        "exp": torch.exp,
        "log": torch.log,
        "sec": lambda t: 1.0 / torch.cos(t),
    }
    ref = next(iter(env.values()), None)
    dtype = ref.dtype if ref is not None else torch.float64
    device = ref.device if ref is not None else None
    memo: dict[int, torch.Tensor] = {}

    def go(x: Expr) -> torch.Tensor:
        key = id(x)
        if key in memo:
            return memo[key]
        out: torch.Tensor
        if isinstance(x, Num):
            out = torch.tensor(float(x.value), dtype=dtype, device=device)
        elif isinstance(x, Var):
            if x.name not in env:
                raise _missing(x.name)
            out = env[x.name]
        elif isinstance(x, Neg):
            out = -go(x.arg)
        elif isinstance(x, Add):
            out = go(x.left) + go(x.right)
        elif isinstance(x, Sub):
            out = go(x.left) - go(x.right)
        elif isinstance(x, Mul):
            out = go(x.left) * go(x.right)
        elif isinstance(x, Div):
            out = go(x.left) / go(x.right)
        elif isinstance(x, Pow):
            out = go(x.base) ** x.exponent
        elif isinstance(x, Call):
            out = funcs[x.func](go(x.arg))
        else:
            raise TypeError(f"not an expression: {x!r}")
        memo[key] = out
        return out

    return go(e)
