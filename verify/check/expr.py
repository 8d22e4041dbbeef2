"""Model expressions inside the kernel: a parser with size limits, and ``arb`` evaluation
(values, forward-mode gradients, and forward-mode Hessians) that checks the domain of every
function on the whole ball.

Standard library and python-flint only; shares no code with :mod:`verify.model`.
"""

from __future__ import annotations

import ast
from fractions import Fraction as Q
from typing import Any

from flint import arb, ctx

from .numbers import MAX_EXPR_CHARS, MAX_EXPR_DEPTH, MAX_EXPR_NODES, MAX_POWER, CheckFailure, exact, num

_FUNCS = {"sin", "cos", "tan", "asin", "acos", "atan", "sqrt", "exp", "log", "sec"}


class DomainFailure(CheckFailure):
    """A function may be undefined on a ball (a denominator may vanish, asin outside (-1, 1)...).
    Raised with link ``"domain"``; each caller re-labels it with its own link."""

    def __init__(self, message: str) -> None:
        super().__init__("domain", message)


def parse_expr(src: Any, names: dict[str, Any], where: str, defs: dict[str, Any] | None = None) -> Any:
    """Parse the grammar of model expressions into nested tuples.

    ``names`` maps parameters to ``("num", q)`` and variables to ``("var", name)``; a name in
    ``defs`` (named definitions) is parsed when first reached and inlined (definitions an expression
    never reaches are not parsed, so they may use names that it must not). Limits (each a
    ``structure`` failure): :data:`MAX_EXPR_CHARS` characters per source, :data:`MAX_EXPR_DEPTH`
    levels and :data:`MAX_EXPR_NODES` nodes with every definition inlined (a chain of definitions
    that square each other is exponential once inlined), integer powers up to :data:`MAX_POWER`.
    ``names`` is extended with the parsed definitions (shared sub-trees)."""
    e = _parse(src, names, where, defs or {}, ())
    _check_size(e, where)
    return e


def _parse(src: Any, names: dict[str, Any], where: str, defs: dict[str, Any], active: tuple[str, ...]) -> Any:
    if not isinstance(src, str):
        raise CheckFailure("structure", f"{where}: expected an expression (a string), found {type(src).__name__}")
    if len(src) > MAX_EXPR_CHARS:
        raise CheckFailure("structure", f"{where}: expression longer than {MAX_EXPR_CHARS} characters")
    try:
        tree = ast.parse(src, mode="eval").body
    except (SyntaxError, ValueError):
        raise CheckFailure("structure", f"{where}: cannot parse {src[:60]!r}") from None
    except (RecursionError, MemoryError):
        raise CheckFailure("structure", f"{where}: expression nested too deeply") from None
    stack: list[tuple[ast.AST, int]] = [(tree, 1)]
    while stack:  # depth before the recursive walk below
        node, depth = stack.pop()
        if depth > MAX_EXPR_DEPTH:
            raise CheckFailure("structure", f"{where}: expression nested deeper than {MAX_EXPR_DEPTH} levels")
        stack.extend((c, depth + 1) for c in ast.iter_child_nodes(node))

    def go(e: ast.AST) -> Any:
        if isinstance(e, ast.Constant) and isinstance(e.value, (int, float)) and not isinstance(e.value, bool):
            return ("num", num(ast.get_source_segment(src, e) or repr(e.value), where))
        if isinstance(e, ast.Name):
            if e.id in defs and e.id not in names:
                if e.id in active:
                    raise CheckFailure("structure", f"{where}: definition '{e.id}' refers to itself")
                names[e.id] = _parse(defs[e.id], names, f"system.definitions.{e.id}", defs, active + (e.id,))
            if e.id not in names:
                raise CheckFailure("structure", f"{where}: unknown name '{e.id}'")
            return names[e.id]
        if isinstance(e, ast.UnaryOp) and isinstance(e.op, (ast.USub, ast.UAdd)):
            return ("neg", go(e.operand)) if isinstance(e.op, ast.USub) else go(e.operand)
        if isinstance(e, ast.BinOp):
            if isinstance(e.op, ast.Pow):
                k = e.right
                if not (isinstance(k, ast.Constant) and isinstance(k.value, int) and not isinstance(k.value, bool)
                        and 0 <= k.value <= MAX_POWER):
                    raise CheckFailure("structure", f"{where}: only integer powers 0..{MAX_POWER} are allowed")
                return ("pow", go(e.left), k.value)
            ops = {ast.Add: "add", ast.Sub: "sub", ast.Mult: "mul", ast.Div: "div"}
            if type(e.op) in ops:
                return (ops[type(e.op)], go(e.left), go(e.right))
        if isinstance(e, ast.Call) and isinstance(e.func, ast.Name) and e.func.id in _FUNCS and len(e.args) == 1 and not e.keywords:
            return ("call", e.func.id, go(e.args[0]))
        raise CheckFailure("structure", f"{where}: unsupported syntax {ast.dump(e)[:60]}")

    return go(tree)


def _children(e: Any) -> tuple[Any, ...]:
    tag = e[0]
    if tag in ("neg", "pow"):
        return (e[1],)
    if tag in ("add", "sub", "mul", "div"):
        return (e[1], e[2])
    if tag == "call":
        return (e[2],)
    return ()


def _check_size(root: Any, where: str) -> None:
    """Nodes and depth of the expression with shared definitions counted once per use (what the
    recursive evaluators walk), computed on the shared DAG in linear time."""
    size: dict[int, tuple[int, int]] = {}
    stack: list[tuple[Any, bool]] = [(root, False)]
    while stack:
        e, done = stack.pop()
        if id(e) in size:
            continue
        kids = _children(e)
        if not done:
            stack.append((e, True))
            stack.extend((c, False) for c in kids if id(c) not in size)
            continue
        n = 1 + sum(size[id(c)][0] for c in kids)
        d = 1 + max((size[id(c)][1] for c in kids), default=0)
        if n > MAX_EXPR_NODES:
            raise CheckFailure("structure", f"{where}: expression larger than {MAX_EXPR_NODES} nodes with its definitions inlined")
        if d > MAX_EXPR_DEPTH:
            raise CheckFailure("structure", f"{where}: expression nested deeper than {MAX_EXPR_DEPTH} levels with its definitions inlined")
        size[id(e)] = (n, d)


_CONST: dict[tuple[Q, int], arb] = {}


def constant(q: Q) -> arb:
    """``exact(q)`` memoised per working precision (constants recur in every evaluation)."""
    key = (q, ctx.prec)
    c = _CONST.get(key)
    if c is None:
        c = _CONST[key] = exact(q)
    return c


def value(e: Any, env: dict[str, arb]) -> arb:
    """Value enclosure only (no gradient) over the balls in ``env``; the same domain checks as
    :func:`evaluate`, which it mirrors (and is tested against)."""
    tag = e[0]
    if tag == "num":
        return constant(e[1])
    if tag == "var":
        return env[e[1]]
    if tag == "neg":
        return -value(e[1], env)
    if tag == "pow":
        v = value(e[1], env)
        r = arb(1)
        for _ in range(e[2]):
            r = r * v
        return r
    if tag in ("add", "sub", "mul", "div"):
        a, b = value(e[1], env), value(e[2], env)
        if tag == "add":
            return a + b
        if tag == "sub":
            return a - b
        if tag == "mul":
            return a * b
        if not (b > 0 or b < 0):
            raise DomainFailure("a denominator may vanish on the box")
        return a / b
    if tag == "call":
        return _apply(e[1], value(e[2], env))[0]
    return _bad(e)


def _bad(e: Any) -> arb:  # pragma: no cover - parse_expr admits only the tags above
    raise CheckFailure("structure", f"unknown expression node {e[0]!r}")


def evaluate(e: Any, env: dict[str, tuple[arb, tuple[arb, ...]]], nd: int) -> tuple[arb, tuple[arb, ...]]:
    """Value and gradient enclosures (forward mode) over the balls in ``env``; checks domains."""
    tag = e[0]
    if tag == "num":
        return constant(e[1]), (arb(0),) * nd
    if tag == "var":
        return env[e[1]]
    if tag == "neg":
        v, g = evaluate(e[1], env, nd)
        return -v, tuple(-x for x in g)
    if tag == "pow":
        v, g = evaluate(e[1], env, nd)
        k = e[2]
        if k == 0:
            return arb(1), (arb(0),) * nd
        p = v
        for _ in range(k - 2):
            p = p * v
        vk = p * v if k >= 2 else v
        dk = (p if k >= 2 else arb(1)) * k
        return vk, tuple(dk * x for x in g)
    if tag in ("add", "sub", "mul", "div"):
        a, ga = evaluate(e[1], env, nd)
        b, gb = evaluate(e[2], env, nd)
        if tag == "add":
            return a + b, tuple(x + y for x, y in zip(ga, gb))
        if tag == "sub":
            return a - b, tuple(x - y for x, y in zip(ga, gb))
        if tag == "mul":
            return a * b, tuple(a * y + b * x for x, y in zip(ga, gb))
        if not (b > 0 or b < 0):
            raise DomainFailure("a denominator may vanish on the box")
        q = a / b
        return q, tuple((x - q * y) / b for x, y in zip(ga, gb))
    a, ga = evaluate(e[2], env, nd)
    v, d = _apply(e[1], a)
    return v, tuple(d * x for x in ga)


def _apply(f: str, a: arb) -> tuple[arb, arb]:
    """Enclosures of f(a) and f'(a) over the ball ``a``, after checking f's domain on all of it."""

    def need(ok: bool, what: str) -> None:
        if not ok:
            raise DomainFailure(f"{f} of {a} ({what})")

    if f == "sin":
        v, d = a.sin(), a.cos()
    elif f == "cos":
        v, d = a.cos(), -a.sin()
    elif f in ("tan", "sec"):
        c = a.cos()
        need(c > 0 or c < 0, "cos may vanish")
        v = a.sin() / c if f == "tan" else 1 / c
        d = 1 + v * v if f == "tan" else v * a.sin() / c
    elif f in ("asin", "acos"):
        need(a > -1 and a < 1, "argument must lie in (-1, 1)")
        s = (1 - a * a).sqrt()
        v, d = (a.asin(), 1 / s) if f == "asin" else (a.acos(), -1 / s)
    elif f == "atan":
        v, d = a.atan(), 1 / (1 + a * a)
    elif f == "sqrt":
        need(a > 0, "argument must be positive")
        v = a.sqrt()
        d = 1 / (2 * v)
    elif f == "exp":
        v = a.exp()
        d = v
    elif f == "log":
        need(a > 0, "argument must be positive")
        v, d = a.log(), 1 / a
    else:  # pragma: no cover - parse_expr admits only _FUNCS
        raise CheckFailure("structure", f"unknown function {f}")
    if not v.is_finite():
        raise DomainFailure(f"enclosure not finite at {f}")
    return v, d


def _outer(a: tuple[arb, ...], b: tuple[arb, ...]) -> list[list[arb]]:
    return [[x * y for y in b] for x in a]


def evaluate2(e: Any, env: dict[str, arb], names: list[str]) -> tuple[arb, tuple[arb, ...], list[list[arb]]]:
    """Value, gradient and Hessian enclosures (second-order forward mode) over the balls in
    ``env``, with respect to the variables ``names`` (in that order); the domain checks of
    :func:`evaluate`. Rules: ``(ab)'' = a b'' + b a'' + a' b'^T + b' a'^T``, the quotient from
    ``a = q b``, ``(a^k)'' = k a^(k-1) a'' + k (k-1) a^(k-2) a' a'^T`` and
    ``f(a)'' = f'(a) a'' + f''(a) a' a'^T`` with ``f''`` of :func:`_second`."""
    nd = len(names)
    zg = (arb(0),) * nd
    zh = [[arb(0)] * nd for _ in range(nd)]
    memo: dict[int, tuple[arb, tuple[arb, ...], list[list[arb]]]] = {}

    def go(e: Any) -> tuple[arb, tuple[arb, ...], list[list[arb]]]:
        hit = memo.get(id(e))
        if hit is not None:
            return hit
        tag = e[0]
        if tag == "num":
            out = (constant(e[1]), zg, zh)
        elif tag == "var":
            out = (env[e[1]], tuple(arb(int(n == e[1])) for n in names), zh)
        elif tag == "neg":
            v, g, h = go(e[1])
            out = (-v, tuple(-x for x in g), [[-x for x in row] for row in h])
        elif tag == "pow":
            v, g, h = go(e[1])
            k = e[2]
            if k == 0:
                out = (arb(1), zg, zh)
            else:
                p0 = arb(1)
                for _ in range(k - 2):
                    p0 = p0 * v
                d2 = p0 * (k * (k - 1))  # k (k-1) v^(k-2)
                p1 = p0 * v if k >= 2 else arb(1)  # v^(k-1)
                d1 = p1 * k
                out = (p1 * v, tuple(d1 * x for x in g), _chain(d1, d2, g, h))
        elif tag in ("add", "sub", "mul", "div"):
            a, ga, ha = go(e[1])
            b, gb, hb = go(e[2])
            if tag in ("add", "sub"):
                s = 1 if tag == "add" else -1
                out = (a + b if s > 0 else a - b, tuple(x + s * y for x, y in zip(ga, gb)),
                       [[x + s * y for x, y in zip(ra, rb)] for ra, rb in zip(ha, hb)])
            elif tag == "mul":
                o1, o2 = _outer(ga, gb), _outer(gb, ga)
                out = (a * b, tuple(a * y + b * x for x, y in zip(ga, gb)),
                       [[a * hb[i][j] + b * ha[i][j] + o1[i][j] + o2[i][j] for j in range(nd)] for i in range(nd)])
            else:
                if not (b > 0 or b < 0):
                    raise DomainFailure("a denominator may vanish on the box")
                q = a / b
                gq = tuple((x - q * y) / b for x, y in zip(ga, gb))
                o1, o2 = _outer(gq, gb), _outer(gb, gq)
                out = (q, gq, [[(ha[i][j] - q * hb[i][j] - o1[i][j] - o2[i][j]) / b for j in range(nd)] for i in range(nd)])
        elif tag == "call":
            a, ga, ha = go(e[2])
            v, d1 = _apply(e[1], a)
            d2 = _second(e[1], a, v, d1)
            out = (v, tuple(d1 * x for x in ga), _chain(d1, d2, ga, ha))
        else:
            _bad(e)
        memo[id(e)] = out
        return out

    return go(e)


def _chain(d1: arb, d2: arb, g: tuple[arb, ...], h: list[list[arb]]) -> list[list[arb]]:
    """Hessian of f(a) from f'(a) = d1, f''(a) = d2, a' = g and a'' = h."""
    return [[d1 * h[i][j] + d2 * g[i] * g[j] for j in range(len(g))] for i in range(len(g))]


def _second(f: str, a: arb, v: arb, d: arb) -> arb:
    """Enclosure of f''(a) over the ball ``a``, from v = f(a) and d = f'(a) (domains already checked
    by :func:`_apply`)."""
    if f in ("sin", "cos", "exp"):
        return v if f == "exp" else -v
    if f == "tan":
        return 2 * v * d
    if f == "sec":
        t = a.sin() / a.cos()
        return v * (t * t + v * v)
    if f in ("asin", "acos"):
        s = (1 - a * a).sqrt()
        r = a / (s * s * s)
        return r if f == "asin" else -r
    if f == "atan":
        return -2 * a * d * d
    if f == "sqrt":
        return -2 * d * d * d
    if f == "log":
        return -(d * d)
    raise CheckFailure("structure", f"unknown function {f}")  # pragma: no cover - parse_expr admits only _FUNCS
