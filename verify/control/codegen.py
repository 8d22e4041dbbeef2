r"""Model expressions turned into fast scalar Python code and into casadi graphs.

The controllers' hot paths must not go through :func:`verify.model.eval_numpy` (a tree walk with
numpy 0-d arrays costs tens of microseconds per call; the ERG target is a few microseconds per
step). This module generates straight-line Python source from expression trees of
:mod:`verify.model.expr`, with one temporary per distinct subexpression (common subexpressions are
evaluated once), ``math`` functions and float constants, and compiles it once. Out-of-domain
arguments raise ``ValueError`` from :mod:`math` (``math domain error``), division by zero
``ZeroDivisionError``: callers turn these into :class:`~verify.errors.DomainError`.

:func:`to_casadi` builds the same expression as a casadi ``SX``/``MX`` graph for the MPC solvers.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from verify.model.expr import Add, Call, Div, Expr, Mul, Neg, Num, Pow, Sub, Var

__all__ = ["CodeWriter", "compile_function", "to_casadi"]

_MATH = {
    "sin": "_m.sin",
    "cos": "_m.cos",
    "tan": "_m.tan",
    "asin": "_m.asin",
    "acos": "_m.acos",
    "atan": "_m.atan",
    "sqrt": "_m.sqrt",
    "exp": "_m.exp",
    "log": "_m.log",
}


class CodeWriter:
    """Accumulates straight-line Python statements for expression trees.

    ``expr(e, env)`` returns a Python expression string (a temporary name or a literal) holding the
    value of ``e``, where ``env`` maps variable names to Python expression strings. Structurally
    equal subtrees are emitted once (frozen dataclasses compare by value).
    """

    def __init__(self, prefix: str = "_t") -> None:
        self.lines: list[str] = []
        self._memo: dict[tuple[Expr, tuple[tuple[str, str], ...]], str] = {}
        self._count = 0
        self._prefix = prefix

    def fresh(self) -> str:
        """A new temporary name.

        Returns
        -------
        str
            The prefix and a counter, unused so far.
        """
        self._count += 1
        return f"{self._prefix}{self._count}"

    def emit(self, line: str) -> None:
        """Append one line of source.

        Parameters
        ----------
        line
            Python source, without indentation.
        """
        self.lines.append(line)

    def assign(self, rhs: str) -> str:
        """Emit ``name = rhs`` to a new temporary.

        Parameters
        ----------
        rhs
            A Python expression.

        Returns
        -------
        str
            The temporary's name.
        """
        name = self.fresh()
        self.emit(f"{name} = {rhs}")
        return name

    def expr(self, e: Expr, env: Mapping[str, str]) -> str:
        """Emit the code of an expression tree (each distinct subexpression once).

        Parameters
        ----------
        e
            The expression.
        env
            Variable name -> Python expression of its value.

        Returns
        -------
        str
            A Python expression (a temporary or a constant) with the value of ``e``.
        """
        key_env = tuple(sorted(env.items()))
        return self._go(e, env, key_env)

    def _go(self, e: Expr, env: Mapping[str, str], key_env: tuple[tuple[str, str], ...]) -> str:
        if isinstance(e, Num):
            return repr(float(e.value))
        if isinstance(e, Var):
            if e.name not in env:
                raise KeyError(f"expression uses {e.name!r}, which is not an argument")
            return env[e.name]
        key = (e, key_env)
        hit = self._memo.get(key)
        if hit is not None:
            return hit
        if isinstance(e, Neg):
            rhs = f"-{self._go(e.arg, env, key_env)}"
        elif isinstance(e, (Add, Sub, Mul, Div)):
            op = {Add: "+", Sub: "-", Mul: "*", Div: "/"}[type(e)]
            rhs = f"{self._go(e.left, env, key_env)} {op} {self._go(e.right, env, key_env)}"
        elif isinstance(e, Pow):
            b = self._go(e.base, env, key_env)
            k = e.exponent
            rhs = "1.0" if k == 0 else (" * ".join([b] * k) if k <= 4 else f"{b} ** {k}")
        elif isinstance(e, Call):
            a = self._go(e.arg, env, key_env)
            rhs = f"1.0 / _m.cos({a})" if e.func == "sec" else f"{_MATH[e.func]}({a})"
        else:  # pragma: no cover - the Expr union is closed
            raise TypeError(f"not an expression: {e!r}")
        name = self.assign(rhs)
        self._memo[key] = name
        return name


def compile_function(name: str, args: Sequence[str], body: Sequence[str], *,
                     namespace: Mapping[str, Any] | None = None) -> Callable[..., Any]:
    """Compile ``def name(*args): body`` (``body`` already indented by nothing; this indents it)."""
    src = f"def {name}({', '.join(args)}):\n" + "".join(f"    {line}\n" for line in body)
    ns: dict[str, Any] = {"_m": math}
    if namespace:
        ns.update(namespace)
    code = compile(src, f"<verify.control generated {name}>", "exec")
    exec(code, ns)  # noqa: S102 - source generated here from a validated expression tree
    fn = ns[name]
    fn.__source__ = src  # kept for debugging and tests
    return fn  # type: ignore[no-any-return]


def scalar_function(name: str, exprs: Sequence[Expr], args: Sequence[str]) -> Callable[..., tuple[float, ...]]:
    """``fn(*args) -> tuple`` evaluating ``exprs`` (scalars in, a tuple of floats out)."""
    w = CodeWriter()
    env = {a: a for a in args}
    outs = [w.expr(e, env) for e in exprs]
    w.emit(f"return ({', '.join(outs)},)")
    return compile_function(name, args, w.lines)


def to_casadi(e: Expr, env: Mapping[str, Any]) -> Any:
    """The casadi expression of ``e`` with variables from ``env`` (casadi ``SX``/``MX`` or floats)."""
    import casadi as ca

    memo: dict[int, Any] = {}
    funcs: dict[str, Callable[[Any], Any]] = {
        "sin": ca.sin, "cos": ca.cos, "tan": ca.tan, "asin": ca.asin, "acos": ca.acos,
        "atan": ca.atan, "sqrt": ca.sqrt, "exp": ca.exp, "log": ca.log,
        "sec": lambda a: 1 / ca.cos(a),
    }

    def go(x: Expr) -> Any:
        k = id(x)
        if k in memo:
            return memo[k]
        out: Any
        if isinstance(x, Num):
            out = float(x.value)
        elif isinstance(x, Var):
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
            b = go(x.base)
            out = 1.0 if x.exponent == 0 else b ** x.exponent
        elif isinstance(x, Call):
            out = funcs[x.func](go(x.arg))
        else:  # pragma: no cover
            raise TypeError(f"not an expression: {x!r}")
        memo[k] = out
        return out

    return go(e)
