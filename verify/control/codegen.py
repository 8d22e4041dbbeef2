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

from verify.model.evaluate import arithmetic_ops, function_table
from verify.model.expr import Add, Call, Div, Expr, Mul, Neg, Num, Pow, Sub, Var, fold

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
        def var(x: Var) -> str:
            if x.name not in env:
                raise KeyError(f"expression uses {x.name!r}, which is not an argument")
            return env[x.name]

        def temp(rhs: Callable[..., str]) -> Callable[..., str]:
            """The operation that assigns ``rhs`` to a temporary, once per subexpression and env."""
            def op(x: Expr, *args: str) -> str:
                key = (x, key_env)
                hit = self._memo.get(key)
                if hit is not None:
                    return hit
                name = self.assign(rhs(x, *args))
                self._memo[key] = name
                return name

            return op

        ops: dict[type, Callable[..., str]] = {
            Num: lambda x: repr(float(x.value)),
            Var: var,
            Neg: temp(lambda x, a: f"-{a}"),
            Pow: temp(lambda x, b: "1.0" if x.exponent == 0
                      else (" * ".join([b] * x.exponent) if x.exponent <= 4 else f"{b} ** {x.exponent}")),
            Call: temp(lambda x, a: f"1.0 / _m.cos({a})" if x.func == "sec" else f"{_MATH[x.func]}({a})"),
            **{t: temp(lambda x, a, b: f"{a} {_OP[type(x)]} {b}") for t in _OP},
        }
        return fold(e, ops)


_OP = {Add: "+", Sub: "-", Mul: "*", Div: "/"}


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

    ops = arithmetic_ops(lambda x: float(x.value), lambda x: env[x.name], function_table(ca, one=1))
    ops[Pow] = lambda x, b: 1.0 if x.exponent == 0 else b**x.exponent
    return fold(e, ops)
