"""The expression grammar of model files, its immutable tree, printing and symbolic calculus.

Grammar
-------
An expression is a string parsed with Python's :mod:`ast` and accepted only if every node is in
this whitelist::

    expr   := number | name | expr OP expr | "-" expr | expr "**" k | FUNC "(" expr ")" | "(" expr ")"
    OP     := "+" | "-" | "*" | "/"
    k      := a non-negative integer literal (``x**2``; ``x**-1``, ``x**0.5``, ``x**y`` are rejected)
    FUNC   := sin | cos | tan | asin | acos | atan | sqrt | exp | log | sec      (sec(x) = 1/cos(x))
    number := decimal literal: 12, 0.3, .5, 2.5e5, 1E-3   (no sign, no underscores, no hex, no j)

Precedence and associativity are Python's (``-x**2`` is ``-(x**2)``, ``a - b - c`` is
``(a - b) - c``). Numbers are kept **exact**: the literal ``0.3`` is the rational 3/10 (read from
the source text, never through a binary float). Names are ASCII identifiers that the caller
declares (parameters, definitions, variables); an undeclared name is an error.

The tree
--------
Frozen dataclasses: :class:`Num` (a non-negative terminating decimal), :class:`Var`,
:class:`Neg`, :class:`Add`, :class:`Sub`, :class:`Mul`, :class:`Div`, :class:`Pow` (integer
exponent) and :class:`Call`. :func:`fold` is the one walk over a tree (a table of per-node
operations: printing, substitution, differentiation here, the numpy / interval / torch evaluators
of :mod:`verify.model.evaluate`, the code generator of :mod:`verify.control.codegen`).
:func:`to_string` prints a tree back in the grammar with the minimal
parentheses such that ``parse(to_string(e)) == e`` (structural equality). Rationals that are not
terminating decimals are represented as ``Div(Num(p), Num(q))`` (see :func:`num`).

Calculus
--------
:func:`diff` differentiates symbolically; the smart constructors (:func:`add`, :func:`mul`, ...)
fold 0 and 1 and combine numeric constants (a quotient that is not a terminating decimal stays
``Div(Num(p), Num(q))``). Folding ``0*e`` to ``0`` drops ``e`` and hence its domain restrictions: a
derivative is defined wherever the expression it came from is.
"""

from __future__ import annotations

import ast
import keyword
import re
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from fractions import Fraction
from typing import TypeVar

from verify.errors import InputError
from verify.numeric.exact import is_terminating, decimal_string, exact_string
from verify.numeric.limits import (
    MAX_EXACT_BITS,
    MAX_EXPR_CHARS,
    MAX_EXPR_DEPTH,
    MAX_EXPR_NODES,
    MAX_MAGNITUDE,
    MAX_POWER,
    check_number_text,
)

#: Functions of the grammar (one argument each).
FUNCTIONS: tuple[str, ...] = ("sin", "cos", "tan", "asin", "acos", "atan", "sqrt", "exp", "log", "sec")

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_CLIP = 120  # characters of an expression quoted in an error message
_MAX_LITERAL = Fraction(MAX_MAGNITUDE)  # beyond this a double overflows in the numpy evaluator
_DECIMAL = re.compile(r"^(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?$")


def _clip(text: str) -> str:
    """``text`` cut to :data:`_CLIP` characters for a one-line message."""
    return text if len(text) <= _CLIP else text[: _CLIP - 3] + "..."


# --------------------------------------------------------------------------------------------
# Tree
# --------------------------------------------------------------------------------------------
class _Node:
    """A node prints in the grammar (:func:`to_string`)."""

    __slots__ = ()

    def __str__(self) -> str:
        return to_string(self)  # type: ignore[arg-type]


@dataclass(frozen=True)
class Num(_Node):
    """A non-negative terminating decimal constant (negative constants are ``Neg(Num(..))``)."""

    value: Fraction

    def __post_init__(self) -> None:
        v = Fraction(self.value)
        object.__setattr__(self, "value", v)
        if v < 0 or not is_terminating(v):
            raise ValueError(f"Num holds non-negative terminating decimals only, got {v}")


@dataclass(frozen=True)
class Var(_Node):
    """A named variable (or, before substitution, a parameter or definition name)."""

    name: str



@dataclass(frozen=True)
class Neg(_Node):
    """Unary minus."""

    arg: Expr


@dataclass(frozen=True)
class _BinaryNode(_Node):
    """The fields of the binary operators (:data:`Binary`): ``left`` and ``right`` operands."""

    left: Expr
    right: Expr


@dataclass(frozen=True)
class Add(_BinaryNode):
    """The sum ``left + right``."""


@dataclass(frozen=True)
class Sub(_BinaryNode):
    """The difference ``left - right``."""


@dataclass(frozen=True)
class Mul(_BinaryNode):
    """The product ``left * right``."""


@dataclass(frozen=True)
class Div(_BinaryNode):
    """The quotient ``left / right``."""


@dataclass(frozen=True)
class Pow(_Node):
    """``base ** exponent`` with a non-negative integer exponent."""

    base: Expr
    exponent: int

    def __post_init__(self) -> None:
        if isinstance(self.exponent, bool) or not isinstance(self.exponent, int) or self.exponent < 0:
            raise ValueError(f"Pow exponent must be a non-negative int, got {self.exponent!r}")


@dataclass(frozen=True)
class Call(_Node):
    """``func(arg)`` with ``func`` one of :data:`FUNCTIONS`."""

    func: str
    arg: Expr

    def __post_init__(self) -> None:
        if self.func not in FUNCTIONS:
            raise ValueError(f"unknown function {self.func!r}")


Expr = Num | Var | Neg | Add | Sub | Mul | Div | Pow | Call
Binary = (Add, Sub, Mul, Div)
_OP_SYMBOL = {Add: "+", Sub: "-", Mul: "*", Div: "/"}

ZERO = Num(Fraction(0))
ONE = Num(Fraction(1))


def num(value: Fraction | int | str) -> Expr:
    """The expression of an exact rational: ``Num``, ``Neg(Num)``, or ``Div(Num, Num)`` when the
    value is not a terminating decimal."""
    v = Fraction(value)
    mag = abs(v)
    e: Expr = Num(mag) if is_terminating(mag) else Div(Num(Fraction(mag.numerator)), Num(Fraction(mag.denominator)))
    return Neg(e) if v < 0 else e


# --------------------------------------------------------------------------------------------
# Parsing
# --------------------------------------------------------------------------------------------
_OP_TOKENS: dict[type, str] = {
    ast.Mod: "%", ast.FloorDiv: "//", ast.MatMult: "@", ast.BitXor: "^", ast.BitAnd: "&",
    ast.BitOr: "|", ast.LShift: "<<", ast.RShift: ">>", ast.UAdd: "+", ast.Not: "not", ast.Invert: "~",
}


def is_valid_name(name: str) -> bool:
    """An ASCII identifier that is neither a Python keyword nor a grammar function."""
    return bool(_NAME.match(name)) and not keyword.iskeyword(name) and name not in FUNCTIONS


def parse(text: str, names: Iterable[str], *, where: str = "expression") -> Expr:
    """Parse ``text`` in the grammar of this module.

    Parameters
    ----------
    text
        The expression string.
    names
        The names the expression may use (parameters, definitions, variables).
    where
        Prefix of error messages: the file and field, e.g. ``"models/quad1d/model.toml: maps.phi_u"``.

    Returns
    -------
    Expr
        The tree (definitions and parameters are *not* substituted; see :func:`substitute`).

    Raises
    ------
    InputError
        On a syntax error, a construct outside the grammar, or an undeclared name; the message names
        ``where`` and the offending token.
    """
    if not isinstance(text, str):
        raise InputError(f"{where}: expected an expression string, found {type(text).__name__} {_clip(repr(text))}")
    if len(text) > MAX_EXPR_CHARS:
        raise InputError(f"{where}: expression of {len(text)} characters, longer than the limit of {MAX_EXPR_CHARS}")
    allowed = frozenset(names)
    src = text.strip()
    if not src:
        raise InputError(f"{where}: empty expression")
    quoted = _clip(repr(text))
    try:
        tree = ast.parse(src, mode="eval")
    except SyntaxError as exc:
        raise InputError(f"{where}: cannot parse {quoted}: {exc.msg}") from None
    except (RecursionError, MemoryError):  # e.g. 3,000 unary minus signs: Python's parser gives up
        raise InputError(f"{where}: expression nested deeper than {MAX_EXPR_DEPTH} levels") from None

    def seg(node: ast.AST) -> str:
        s = ast.get_source_segment(src, node)
        return s if s is not None else type(node).__name__

    def bad(node: ast.AST, what: str, token: str | None = None) -> InputError:
        return InputError(
            f"{where}: {what} '{_clip(seg(node)) if token is None else token}' is not allowed in {quoted} "
            f"(allowed: decimal numbers, declared names, + - * /, unary -, ** k, {', '.join(FUNCTIONS)})"
        )

    def conv(node: ast.AST, depth: int = 1, power: int = 1) -> Expr:
        """``depth``: of this node; ``power``: the product of the exponents of the enclosing powers."""
        if depth > MAX_EXPR_DEPTH:
            raise InputError(f"{where}: expression nested deeper than {MAX_EXPR_DEPTH} levels in {quoted}")
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                raise bad(node, "constant")
            s = seg(node)
            if not _DECIMAL.match(s):
                raise bad(node, "numeric literal")
            check_number_text(s, f"{where}: numeric literal")
            value = Fraction(s)
            if value > _MAX_LITERAL:
                raise InputError(f"{where}: numeric literal '{s}' is too large")
            return Num(value)
        if isinstance(node, ast.Name):
            if node.id not in allowed:
                if node.id in FUNCTIONS:
                    raise InputError(f"{where}: function '{node.id}' used without an argument in {quoted}")
                raise InputError(f"{where}: unknown name '{node.id}' in {quoted}")
            return Var(node.id)
        if isinstance(node, ast.UnaryOp):
            if not isinstance(node.op, ast.USub):
                raise bad(node, "unary operator", _OP_TOKENS.get(type(node.op), type(node.op).__name__))
            return Neg(conv(node.operand, depth + 1, power))
        if isinstance(node, ast.BinOp):
            if isinstance(node.op, ast.Pow):
                k = node.right
                if (
                    not isinstance(k, ast.Constant)
                    or isinstance(k.value, bool)
                    or not isinstance(k.value, int)
                    or not re.fullmatch(r"[0-9]+", seg(k))
                ):
                    raise InputError(
                        f"{where}: exponent must be a non-negative integer literal, found '{_clip(seg(k))}' in {quoted}"
                    )
                kk = int(seg(k)) if len(seg(k)) <= 6 else MAX_POWER + 1
                if kk > MAX_POWER:
                    raise InputError(f"{where}: exponent {_clip(seg(k))} is larger than the limit of {MAX_POWER} in {quoted}")
                if power * max(kk, 1) > MAX_POWER:
                    raise InputError(f"{where}: nested powers amount to an exponent of {power * kk}, larger than the "
                                     f"limit of {MAX_POWER}, in {quoted}")
                return Pow(conv(node.left, depth + 1, power * max(kk, 1)), kk)
            ops: dict[type, Callable[[Expr, Expr], Expr]] = {ast.Add: Add, ast.Sub: Sub, ast.Mult: Mul, ast.Div: Div}
            for op_type, cls in ops.items():
                if isinstance(node.op, op_type):
                    return cls(conv(node.left, depth + 1, power), conv(node.right, depth + 1, power))
            raise bad(node, "operator", _OP_TOKENS.get(type(node.op), type(node.op).__name__))
        if isinstance(node, ast.Call):
            func = node.func
            if not isinstance(func, ast.Name) or func.id not in FUNCTIONS:
                raise bad(func, "function")
            if node.keywords or len(node.args) != 1 or isinstance(node.args[0], ast.Starred):
                raise InputError(f"{where}: {func.id} takes exactly one argument, found '{_clip(seg(node))}' in {quoted}")
            return Call(func.id, conv(node.args[0], depth + 1, power))
        raise bad(node, f"construct ({type(node).__name__})")

    return conv(tree.body)


# --------------------------------------------------------------------------------------------
# Printing
# --------------------------------------------------------------------------------------------
_PREC = {Add: 1, Sub: 1, Mul: 2, Div: 2, Neg: 3, Pow: 4}
_ATOM = 5


def _prec(e: Expr) -> int:
    return _PREC.get(type(e), _ATOM)


def _print_binary(e: _BinaryNode, left: str, right: str) -> str:
    p = _PREC[type(e)]
    if _prec(e.left) < p:
        left = f"({left})"
    if _prec(e.right) <= p:  # left-associative: equal precedence on the right needs ()
        right = f"({right})"
    return f"{left} {_OP_SYMBOL[type(e)]} {right}"


# Operand of unary minus: anything binding at least as tightly (Neg, Pow, atoms).
_PRINT: dict[type, Callable[..., str]] = {
    Num: lambda e: decimal_string(e.value),
    Var: lambda e: e.name,
    Call: lambda e, a: f"{e.func}({a})",
    Neg: lambda e, a: "-" + (a if _prec(e.arg) >= _PREC[Neg] else f"({a})"),
    Pow: lambda e, b: (b if _prec(e.base) == _ATOM else f"({b})") + f"**{e.exponent}",
    **{t: _print_binary for t in Binary},
}


def to_string(e: Expr) -> str:
    """Print ``e`` in the grammar, with the parentheses needed for ``parse(to_string(e)) == e``."""
    return fold(e, _PRINT)


def short(e: Expr, limit: int = 100) -> str:
    """:func:`to_string`, truncated for error messages."""
    s = to_string(e)
    return s if len(s) <= limit else s[: limit - 3] + "..."


# --------------------------------------------------------------------------------------------
# Structure
# --------------------------------------------------------------------------------------------
def children(e: Expr) -> tuple[Expr, ...]:
    """The direct subexpressions of ``e``.

    Parameters
    ----------
    e
        An expression.

    Returns
    -------
    tuple of Expr
        Operands in order (empty for a number or a variable).
    """
    return tuple(getattr(e, f) for f in _OPERANDS.get(type(e), ()))


_T = TypeVar("_T")


def fold(e: Expr, ops: Mapping[type, Callable[..., _T]], *, after: Callable[[Expr, _T], None] | None = None) -> _T:
    """The one walk over an expression tree: every evaluator, printer and transformer is a table.

    Each distinct node (by identity: a shared subtree is visited once) is visited after its
    children, left operand before right: the order of a recursive evaluator that memoises by
    ``id`` (the depth of a tree is bounded by :func:`check_limits`).

    Parameters
    ----------
    e
        The expression.
    ops
        The backend: node type -> ``op(node, *child_values)``, the child values in the order of
        :func:`children` (``op(node)`` for :class:`Num` and :class:`Var`).
    after
        Called as ``after(node, value)`` once a node's value is computed (e.g. a finiteness check
        that raises).

    Returns
    -------
    object
        The value of ``e`` (what ``ops`` computes at the root).

    Raises
    ------
    TypeError
        On a node that is not an expression of the grammar (or has no entry in ``ops``).
    """
    memo: dict[int, _T] = {}

    def go(x: Expr) -> _T:
        key = id(x)
        if key in memo:
            return memo[key]
        op = ops.get(type(x))
        if op is None:
            raise TypeError(f"not an expression: {x!r}")
        out = op(x, *[go(getattr(x, f)) for f in _OPERANDS[type(x)]])
        if after is not None:
            after(x, out)
        memo[key] = out
        return out

    return go(e)


#: Node type -> the fields holding its operands, in order (what :func:`children` returns).
_OPERANDS: dict[type, tuple[str, ...]] = {
    Num: (), Var: (), Neg: ("arg",), Call: ("arg",), Pow: ("base",),
    Add: ("left", "right"), Sub: ("left", "right"), Mul: ("left", "right"), Div: ("left", "right"),
}


def free_vars(e: Expr) -> frozenset[str]:
    """Names of all :class:`Var` nodes in ``e``."""
    out: set[str] = set()
    seen: set[int] = set()
    stack = [e]
    while stack:
        x = stack.pop()
        if id(x) in seen:
            continue
        seen.add(id(x))
        if isinstance(x, Var):
            out.add(x.name)
        stack.extend(children(x))
    return frozenset(out)


def tree_measures(e: Expr, *, cap: int = MAX_EXPR_NODES) -> tuple[int, int, int]:
    """``(nodes, depth, power)`` of ``e`` counted as a tree: a shared subtree (an inlined definition)
    counts once per use, as a printer or a non-memoising evaluator would see it. ``power`` is the
    largest product of the exponents of nested powers on a path (``(x**8)**8``: 64). Linear in the
    number of distinct nodes (memoised by identity, iterative); counts saturate at ``cap + 1``."""
    memo: dict[int, tuple[int, int, int]] = {}
    stack: list[tuple[Expr, bool]] = [(e, False)]
    while stack:
        x, ready = stack.pop()
        if id(x) in memo:
            continue
        kids = children(x)
        if not ready:
            stack.append((x, True))
            stack.extend((c, False) for c in kids if id(c) not in memo)
            continue
        sub = [memo[id(c)] for c in kids]
        nodes = min(1 + sum(m[0] for m in sub), cap + 1)
        depth = min(1 + max((m[1] for m in sub), default=0), cap + 1)
        power = min(max((m[2] for m in sub), default=1), cap + 1)
        if isinstance(x, Pow):
            power = min(power * max(x.exponent, 1), cap + 1)
        memo[id(x)] = (nodes, depth, power)
    return memo[id(e)]


def check_limits(e: Expr, where: str) -> None:
    """Raise :class:`InputError` naming ``where`` if ``e`` (with its definitions inlined) exceeds
    :data:`~verify.numeric.limits.MAX_EXPR_NODES`, :data:`~verify.numeric.limits.MAX_EXPR_DEPTH` or
    :data:`~verify.numeric.limits.MAX_POWER` (definitions that square each other grow exponentially when
    inlined; each one alone is within the limits of :func:`parse`)."""
    nodes, depth, power = tree_measures(e)
    if nodes > MAX_EXPR_NODES:
        raise InputError(f"{where}: expression larger than {MAX_EXPR_NODES} nodes with its definitions inlined")
    if depth > MAX_EXPR_DEPTH:
        raise InputError(f"{where}: expression nested deeper than {MAX_EXPR_DEPTH} levels with its definitions inlined")
    if power > MAX_POWER:
        raise InputError(f"{where}: nested powers amount to an exponent of {power if power <= MAX_EXPR_NODES else 'more than ' + str(MAX_EXPR_NODES)}, "
                         f"larger than the limit of {MAX_POWER}, with its definitions inlined")


def substitute(e: Expr, mapping: Mapping[str, Expr]) -> Expr:
    """Replace every ``Var(name)`` with ``name`` in ``mapping`` by ``mapping[name]`` (simultaneously,
    not recursively). Unchanged subtrees are returned as the same objects, and replacements are
    shared, not copied, so evaluators that memoise by node identity evaluate them once."""
    return fold(e, {**_REBUILD, Var: lambda x: mapping.get(x.name, x)})


# The node again when its children are the same objects, else a new node with the new children.
_REBUILD: dict[type, Callable[..., Expr]] = {
    Num: lambda x: x,
    Var: lambda x: x,
    Neg: lambda x, a: x if a is x.arg else Neg(a),
    Pow: lambda x, a: x if a is x.base else Pow(a, x.exponent),
    Call: lambda x, a: x if a is x.arg else Call(x.func, a),
    **{t: (lambda x, a, b: x if (a is x.left and b is x.right) else type(x)(a, b)) for t in Binary},
}


def inline_definitions(definitions: Mapping[str, Expr], *, where: str = "definitions") -> dict[str, Expr]:
    """Expand definitions that refer to other definitions; reject cycles.

    Returns a mapping from each definition name to its expression free of definition names.

    Raises
    ------
    InputError
        If a definition refers to itself, directly or through others (the message shows the cycle).
    """
    done: dict[str, Expr] = {}
    state: dict[str, int] = {}  # 1 = in progress, 2 = done
    chain: dict[str, int] = {}  # longest chain of references from a definition

    def visit(name: str, path: list[str]) -> Expr:
        if state.get(name) == 2:
            return done[name]
        if state.get(name) == 1:
            cycle = path[path.index(name):] + [name]
            raise InputError(f"{where}: cyclic definitions {' -> '.join(cycle)}")
        if len(path) >= MAX_EXPR_DEPTH:  # bounds the recursion; chain[] below catches the same in any order
            raise InputError(f"{where}: definitions refer to each other more than {MAX_EXPR_DEPTH} levels deep "
                             f"({' -> '.join(path[:2])} -> ... -> {name})")
        state[name] = 1
        body = definitions[name]
        deps = sorted(free_vars(body) & definitions.keys())
        sub = {d: visit(d, path + [name]) for d in deps}
        chain[name] = 1 + max((chain[d] for d in deps), default=0)
        if chain[name] > MAX_EXPR_DEPTH:
            raise InputError(f"{where}: definitions refer to each other more than {MAX_EXPR_DEPTH} levels deep "
                             f"(through {name})")
        done[name] = substitute(body, sub) if sub else body
        state[name] = 2
        return done[name]

    for name in definitions:
        visit(name, [])
    return done


# --------------------------------------------------------------------------------------------
# Smart constructors (light simplification): each takes expressions and returns an Expr
# --------------------------------------------------------------------------------------------
def _const(e: Expr) -> Fraction | None:
    """The value of a numeric constant written as ``Num`` or ``Neg(Num)``, else None."""
    if isinstance(e, Num):
        return e.value
    if isinstance(e, Neg) and isinstance(e.arg, Num):
        return -e.arg.value
    return None


def is_zero(e: Expr) -> bool:
    """True when the expression ``e`` is the constant 0 (``Num(0)`` or ``Neg(Num(0))``)."""
    return _const(e) == 0


def neg(a: Expr) -> Expr:
    """``-a``, simplified (``--a`` is ``a``, ``-0`` is ``0``)."""
    if is_zero(a):
        return ZERO
    if isinstance(a, Neg):
        return a.arg
    return Neg(a)


def add(a: Expr, b: Expr) -> Expr:
    """``a + b``, simplified: two constants folded exactly, ``0 + b`` is ``b``, ``a + 0`` is ``a``,
    ``a + -c`` is ``a - c``."""
    ca, cb = _const(a), _const(b)
    if ca is not None and cb is not None:
        return num(ca + cb)
    if ca == 0:
        return b
    if cb == 0:
        return a
    if isinstance(b, Neg):
        return Sub(a, b.arg)
    return Add(a, b)


def sub(a: Expr, b: Expr) -> Expr:
    """``a - b``, simplified: two constants folded exactly, ``a - 0`` is ``a``, ``0 - b`` is ``-b``,
    ``a - -c`` is ``a + c``."""
    ca, cb = _const(a), _const(b)
    if ca is not None and cb is not None:
        return num(ca - cb)
    if cb == 0:
        return a
    if ca == 0:
        return neg(b)
    if isinstance(b, Neg):
        return Add(a, b.arg)
    return Sub(a, b)


def mul(a: Expr, b: Expr) -> Expr:
    """``a * b``, simplified: two constants folded exactly, a factor 0 absorbs, a factor 1 drops, a
    factor -1 negates, and a negated factor moves the sign outside."""
    ca, cb = _const(a), _const(b)
    if ca is not None and cb is not None:
        return num(ca * cb)
    if ca == 0 or cb == 0:
        return ZERO
    if ca == 1:
        return b
    if cb == 1:
        return a
    if ca == -1:
        return neg(b)
    if cb == -1:
        return neg(a)
    if isinstance(a, Neg):
        return neg(mul(a.arg, b))
    if isinstance(b, Neg):
        return neg(mul(a, b.arg))
    return Mul(a, b)


def div(a: Expr, b: Expr) -> Expr:
    """``a / b``, simplified: two constants folded exactly (``b`` not 0), ``0 / b`` is 0 (``b`` not
    0), ``a / 1`` is ``a``, ``a / -1`` is ``-a``, and a negated ``a`` moves the sign outside."""
    ca, cb = _const(a), _const(b)
    if ca is not None and cb is not None and cb != 0:
        return num(ca / cb)  # Div(Num(p), Num(q)) again when not a terminating decimal
    if is_zero(a) and cb != 0:
        return ZERO
    if cb == 1:
        return a
    if cb == -1:
        return neg(a)
    if isinstance(a, Neg):
        return neg(div(a.arg, b))
    return Div(a, b)


def power(a: Expr, k: int) -> Expr:
    """``a ** k``, simplified (``a**0`` is 1, ``a**1`` is ``a``, constants folded exactly).

    Parameters
    ----------
    a
        The base.
    k
        The integer exponent.

    Returns
    -------
    Expr
    """
    if k == 0:
        return ONE
    if k == 1:
        return a
    ca = _const(a)
    if ca is not None:
        return num(ca**k)
    return Pow(a, k)


def call(func: str, a: Expr) -> Expr:
    """The function call ``func(a)``.

    Parameters
    ----------
    func
        A function name of the grammar (``sin``, ``cos``, ``exp``, ...).
    a
        The argument.

    Returns
    -------
    Expr
    """
    return Call(func, a)


# --------------------------------------------------------------------------------------------
# Differentiation
# --------------------------------------------------------------------------------------------
def diff(e: Expr, var: str) -> Expr:
    """Symbolic derivative of ``e`` with respect to the variable ``var``.

    Rules: sum, product and quotient rules; ``(a**k)' = k a**(k-1) a'``;
    ``sin' = cos``, ``cos' = -sin``, ``tan' = sec**2``, ``asin' = 1/sqrt(1 - a**2)``,
    ``acos' = -1/sqrt(1 - a**2)``, ``atan' = 1/(1 + a**2)``, ``sqrt' = 1/(2 sqrt)``,
    ``exp' = exp``, ``log' = 1/a``, ``sec' = sec tan``; each times the inner derivative.
    """
    return fold(e, {**_DIFF, Var: lambda x: ONE if x.name == var else ZERO})


def _diff_div(x: Div, da: Expr, db: Expr) -> Expr:
    if is_zero(db):
        return div(da, x.right)
    return div(sub(mul(da, x.right), mul(x.left, db)), power(x.right, 2))


# Node, derivatives of its children -> derivative of the node (Var depends on the variable).
_DIFF: dict[type, Callable[..., Expr]] = {
    Num: lambda x: ZERO,
    Neg: lambda x, da: neg(da),
    Add: lambda x, da, db: add(da, db),
    Sub: lambda x, da, db: sub(da, db),
    Mul: lambda x, da, db: add(mul(da, x.right), mul(x.left, db)),
    Div: _diff_div,
    Pow: lambda x, db: ZERO if x.exponent == 0 or is_zero(db)
    else mul(mul(num(x.exponent), power(x.base, x.exponent - 1)), db),
    Call: lambda x, da: ZERO if is_zero(da) else mul(_outer_derivative(x), da),
}


def _outer_derivative(c: Call) -> Expr:
    a = c.arg
    f = c.func
    if f == "sin":
        return Call("cos", a)
    if f == "cos":
        return neg(Call("sin", a))
    if f == "tan":
        return power(Call("sec", a), 2)
    if f == "asin":
        return div(ONE, Call("sqrt", sub(ONE, power(a, 2))))
    if f == "acos":
        return neg(div(ONE, Call("sqrt", sub(ONE, power(a, 2)))))
    if f == "atan":
        return div(ONE, add(ONE, power(a, 2)))
    if f == "sqrt":
        return div(ONE, mul(num(2), c))
    if f == "exp":
        return c
    if f == "log":
        return div(ONE, a)
    if f == "sec":
        return mul(c, Call("tan", a))
    raise ValueError(f"unknown function {f!r}")  # pragma: no cover - Call validates func


# --------------------------------------------------------------------------------------------
# Exact rational evaluation
# --------------------------------------------------------------------------------------------
class NotRationalError(InputError):
    """The expression calls a transcendental function (or divides by zero): no exact rational value."""


class ExactTooLargeError(InputError):
    """An exact intermediate value beyond :data:`~verify.numeric.limits.MAX_EXACT_BITS` (minutes of
    big-integer arithmetic otherwise)."""


def _bits(v: Fraction) -> int:
    return max(v.numerator.bit_length(), v.denominator.bit_length())


def _bounded(v: Fraction, e: Expr) -> Fraction:
    if _bits(v) > MAX_EXACT_BITS:
        raise ExactTooLargeError(f"exact value of '{short(e)}' needs more than {MAX_EXACT_BITS} bits")
    return v


def eval_exact(e: Expr, env: Mapping[str, Fraction] | None = None) -> Fraction:
    """Exact value of a rational expression (no function calls) at exact variable values.

    Raises :class:`NotRationalError` for a function call or a division by zero, and
    :class:`ExactTooLargeError` when a numerator or denominator would exceed
    :data:`~verify.numeric.limits.MAX_EXACT_BITS` bits (checked before each power is computed)."""
    env = env or {}
    if isinstance(e, Num):
        return e.value
    if isinstance(e, Var):
        if e.name not in env:
            raise NotRationalError(f"no exact value for '{e.name}'")
        return Fraction(env[e.name])
    if isinstance(e, Neg):
        return -eval_exact(e.arg, env)
    if isinstance(e, Add):
        return _bounded(eval_exact(e.left, env) + eval_exact(e.right, env), e)
    if isinstance(e, Sub):
        return _bounded(eval_exact(e.left, env) - eval_exact(e.right, env), e)
    if isinstance(e, Mul):
        return _bounded(eval_exact(e.left, env) * eval_exact(e.right, env), e)
    if isinstance(e, Div):
        den = eval_exact(e.right, env)
        if den == 0:
            raise NotRationalError(f"division by zero in '{short(e)}'")
        return _bounded(eval_exact(e.left, env) / den, e)
    if isinstance(e, Pow):
        base = eval_exact(e.base, env)
        if _bits(base) * e.exponent > MAX_EXACT_BITS + e.exponent:
            raise ExactTooLargeError(f"exact value of '{short(e)}' needs more than {MAX_EXACT_BITS} bits")
        return base**e.exponent
    if isinstance(e, Call):
        raise NotRationalError(f"'{e.func}' has no exact rational value in '{short(e)}'")
    raise TypeError(f"not an expression: {e!r}")
