"""The trusted kernel: re-validates a certificate from its own data, exactly.

Imports only the standard library and python-flint (``arb`` balls with outward rounding). It
shares no code with the modules that produced the certificate: it re-parses the expression of
phi_u, re-builds every constraint from the network weights, and accepts a claim only if every link
below holds. Numbers mean exactly what they spell (a JSON number or decimal string is that decimal,
``"p/q"`` is that ratio).

Links, in the order they are checked (the first that fails is reported):

1. ``structure``   shapes, names, finiteness; ``A, B`` the Brunovsky chain when a system is given.
2. ``gain``        P symmetric positive definite; decay ``(A+BK)'P + P(A+BK) + kappa P <= 0``.
3. ``bound``       ``beta = u_bar/u_scale - epsilon > 0``; the origin in the workspace.
4. ``epsilon``     the box tree tiles the workspace (pre-order bisection, complete by construction);
                   on each leaf box ``B`` the mean-value enclosure
                   ``|g(m)| + sum_i |dg_i(B)| r_i <= epsilon`` of ``g = phi_u/u_scale - N``, with
                   ``dg(B)`` from forward-mode ``arb`` differentiation of phi_u and the Clarke
                   gradient enclosure of ``N`` (Lebourg's mean-value theorem). Each evaluation
                   checks the domain of every function (phi_u must be defined on the whole box).
5. ``faces``       ``level * a'P^-1 a <= b^2`` for every workspace face ``a'z = b`` (exact).
6. ``inclusion``   the activation tree covers every sign pattern (each node splits one neuron into
                   ``pre <= 0`` / ``pre >= 0``; a layer may be split only once the layers before it
                   are fixed); each leaf carries multipliers ``y >= 0`` for its rows ``M z <= m``
                   and ``-m'y - 1/4 (M'y)' P^-1 (M'y) >= level`` (weak duality: a lower bound of
                   ``z'Pz`` on the leaf, exact in rationals, valid for any ``y >= 0``).
7. ``witnesses``   ``epsilon_lower`` and ``level_upper`` re-evaluate as claimed.

A certificate with ``"method": "direct"`` has no network, workspace or epsilon (see
:class:`DirectCertificate`): its links are ``gain``, ``bound``, ``direct`` (a box tree on phi_u
itself covering E(P, level)) and ``witnesses`` (``level_upper`` violates |phi_u| <= u_bar).

Row order of a leaf (the multipliers follow it): the path's split constraints in path order, then
for each network input ``i`` the rows ``(Tz)_i <= upper_i`` and ``-(Tz)_i <= -lower_i``, then for a
fully fixed leaf the output row ``-s (c'z) <= s c_0 - beta`` (one multiplier list per sign
``s = +1`` in ``"y+"`` and ``s = -1`` in ``"y-"``). A partially fixed leaf has one list ``"y"``
bounding ``z'Pz`` on the whole leaf.
"""

from __future__ import annotations

import ast
import json
from fractions import Fraction as Q
from typing import Any

from flint import arb, ctx, fmpq

#: Working precision (bits) of arb inside the kernel; set on entry and restored on exit.
PREC = 64


class CheckFailure(Exception):
    """A link of the certificate does not hold. ``link`` names it."""

    def __init__(self, link: str, message: str) -> None:
        super().__init__(f"{link}: {message}")
        self.link = link


# ---------------------------------------------------------------- exact numbers --------------
def load_exact(text: str) -> Any:
    """JSON with every number as an exact Fraction of the decimal it spells."""
    return json.loads(text, parse_float=Q, parse_int=Q)


def num(x: Any, where: str) -> Q:
    if isinstance(x, Q):
        return x
    if isinstance(x, str):
        try:
            return Q(x.strip())
        except (ValueError, ZeroDivisionError):
            pass
    raise CheckFailure("structure", f"{where}: expected an exact number, found {x!r}")


def vec(x: Any, n: int | None, where: str) -> list[Q]:
    if not isinstance(x, list) or (n is not None and len(x) != n):
        raise CheckFailure("structure", f"{where}: expected a list of {n} numbers")
    return [num(v, f"{where}[{i}]") for i, v in enumerate(x)]


def mat(x: Any, r: int, c: int, where: str) -> list[list[Q]]:
    if not isinstance(x, list) or len(x) != r:
        raise CheckFailure("structure", f"{where}: expected {r} rows")
    return [vec(row, c, f"{where}[{i}]") for i, row in enumerate(x)]


def ball(lo: Q, hi: Q) -> arb:
    """An arb ball containing the rational interval [lo, hi]."""
    a, b = arb(fmpq(lo.numerator, lo.denominator)), arb(fmpq(hi.numerator, hi.denominator))
    return a.union(b)


def exact(x: Q) -> arb:
    return arb(fmpq(x.numerator, x.denominator))


# ---------------------------------------------------------------- exact linear algebra -------
def inverse(M: list[list[Q]]) -> list[list[Q]]:
    n = len(M)
    A = [row[:] + [Q(int(i == j)) for j in range(n)] for i, row in enumerate(M)]
    for c in range(n):
        p = next((r for r in range(c, n) if A[r][c] != 0), None)
        if p is None:
            raise CheckFailure("gain", "P is singular")
        A[c], A[p] = A[p], A[c]
        piv = A[c][c]
        A[c] = [v / piv for v in A[c]]
        for r in range(n):
            if r != c and A[r][c] != 0:
                f = A[r][c]
                A[r] = [a - f * b for a, b in zip(A[r], A[c])]
    return [row[n:] for row in A]


def psd_pivots(M: list[list[Q]]) -> tuple[bool, bool]:
    """(positive definite, positive semidefinite) of a symmetric matrix, by exact symmetric
    elimination (a zero pivot is allowed for PSD only when its whole row is zero)."""
    A = [row[:] for row in M]
    n, pd = len(A), True
    for k in range(n):
        d = A[k][k]
        if d < 0:
            return False, False
        if d == 0:
            pd = False
            if any(A[k][j] != 0 for j in range(k, n)):
                return False, False
            continue
        for i in range(k + 1, n):
            f = A[i][k] / d
            if f:
                for j in range(k, n):
                    A[i][j] -= f * A[k][j]
    return pd, True


def quad(u: list[Q], M: list[list[Q]]) -> Q:
    return sum((u[i] * sum((M[i][j] * u[j] for j in range(len(u))), Q(0)) for i in range(len(u))), Q(0))


# ---------------------------------------------------------------- expressions (arb, AD) -------
_FUNCS = {"sin", "cos", "tan", "asin", "acos", "atan", "sqrt", "exp", "log", "sec"}


def parse_expr(src: str, names: dict[str, Any], where: str, defs: dict[str, str] | None = None,
               _active: tuple[str, ...] = ()) -> Any:
    """Parse the grammar of model expressions into nested tuples; ``names`` maps parameters to
    ``("num", q)`` and variables to ``("var", name)``; a name in ``defs`` (named definitions) is
    parsed when first reached and inlined (definitions that phi_u never reaches are not parsed,
    so they may use names such as states that phi_u must not)."""
    defs = defs or {}
    try:
        tree = ast.parse(src, mode="eval").body
    except SyntaxError:
        raise CheckFailure("structure", f"{where}: cannot parse {src!r}") from None

    def go(e: ast.AST) -> Any:
        if isinstance(e, ast.Constant) and isinstance(e.value, (int, float)) and not isinstance(e.value, bool):
            return ("num", Q(ast.get_source_segment(src, e) or repr(e.value)))
        if isinstance(e, ast.Name):
            if e.id in defs and e.id not in names:
                if e.id in _active:
                    raise CheckFailure("structure", f"{where}: definition '{e.id}' refers to itself")
                names[e.id] = parse_expr(defs[e.id], names, f"system.definitions.{e.id}", defs, _active + (e.id,))
            if e.id not in names:
                raise CheckFailure("structure", f"{where}: unknown name '{e.id}'")
            return names[e.id]
        if isinstance(e, ast.UnaryOp) and isinstance(e.op, (ast.USub, ast.UAdd)):
            return ("neg", go(e.operand)) if isinstance(e.op, ast.USub) else go(e.operand)
        if isinstance(e, ast.BinOp):
            if isinstance(e.op, ast.Pow):
                k = e.right
                if not (isinstance(k, ast.Constant) and isinstance(k.value, int) and k.value >= 0):
                    raise CheckFailure("structure", f"{where}: only non-negative integer powers are allowed")
                return ("pow", go(e.left), k.value)
            ops = {ast.Add: "add", ast.Sub: "sub", ast.Mult: "mul", ast.Div: "div"}
            if type(e.op) in ops:
                return (ops[type(e.op)], go(e.left), go(e.right))
        if isinstance(e, ast.Call) and isinstance(e.func, ast.Name) and e.func.id in _FUNCS and len(e.args) == 1 and not e.keywords:
            return ("call", e.func.id, go(e.args[0]))
        raise CheckFailure("structure", f"{where}: unsupported syntax {ast.dump(e)[:60]}")

    return go(tree)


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
            raise CheckFailure("epsilon", "phi_u may be undefined: a denominator may vanish on a box")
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
            raise CheckFailure("epsilon", "phi_u may be undefined: a denominator may vanish on a box")
        q = a / b
        return q, tuple((x - q * y) / b for x, y in zip(ga, gb))
    a, ga = evaluate(e[2], env, nd)
    v, d = _apply(e[1], a)
    return v, tuple(d * x for x in ga)


def _apply(f: str, a: arb) -> tuple[arb, arb]:
    """Enclosures of f(a) and f'(a) over the ball ``a``, after checking f's domain on all of it."""

    def need(ok: bool, what: str) -> None:
        if not ok:
            raise CheckFailure("epsilon", f"phi_u may be undefined: {f} of {a} ({what})")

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
        raise CheckFailure("epsilon", f"phi_u enclosure not finite at {f}")
    return v, d


# ---------------------------------------------------------------- the network ----------------
class Net:
    """The certificate's network with exact rational weights."""

    def __init__(self, d: Any) -> None:
        if not isinstance(d, dict) or not isinstance(d.get("inputs"), list) or not isinstance(d.get("layers"), list):
            raise CheckFailure("structure", "network: expected 'inputs' and 'layers'")
        self.inputs = [str(s) for s in d["inputs"]]
        self.W: list[list[list[Q]]] = []
        self.b: list[list[Q]] = []
        fan = len(self.inputs)
        for k, layer in enumerate(d["layers"]):
            w = layer.get("weight") if isinstance(layer, dict) else None
            if not isinstance(w, list) or not w:
                raise CheckFailure("structure", f"network.layers[{k}].weight: expected a matrix")
            self.W.append(mat(w, len(w), fan, f"network.layers[{k}].weight"))
            self.b.append(vec(layer.get("bias"), len(w), f"network.layers[{k}].bias"))
            fan = len(w)
        if fan != 1 or not self.W:
            raise CheckFailure("structure", "network: the last layer must have one output")
        self.Wa = [[[exact(x) for x in row] for row in W] for W in self.W]
        self.ba = [[exact(x) for x in b] for b in self.b]

    @property
    def hidden(self) -> list[int]:
        return [len(b) for b in self.b[:-1]]

    def forward(self, x: list[Q]) -> Q:
        h = x
        for k, (W, b) in enumerate(zip(self.W, self.b)):
            h = [sum((w * v for w, v in zip(row, h)), bj) for row, bj in zip(W, b)]
            if k < len(self.W) - 1:
                h = [max(v, Q(0)) for v in h]
        return h[0]

    def forward_arb(self, x: list[Q]) -> arb:
        """Enclosure of N(x) in ball arithmetic (a ReLU of a ball that may straddle 0 is
        enclosed by the union of the ball's non-negative part and 0)."""
        h = [exact(v) for v in x]
        last = len(self.Wa) - 1
        for k, (W, b) in enumerate(zip(self.Wa, self.ba)):
            h = [_dot(row, h, bj) for row, bj in zip(W, b)]
            if k < last:
                h = [_relu(v) for v in h]
        return h[0]

    def clarke(self, lo: list[Q], hi: list[Q]) -> list[arb]:
        """Enclosure of the Clarke generalized gradient of N over the box [lo, hi]: each neuron's
        derivative factor is 1 where its pre-activation ball is certainly positive, 0 where it is
        certainly non-positive, and the interval [0, 1] otherwise (always a valid enclosure)."""
        h = [ball(a, b) for a, b in zip(lo, hi)]
        J: list[list[arb]] | None = None  # Jacobian of the current layer w.r.t. the inputs
        for k, (W, b) in enumerate(zip(self.Wa, self.ba)):
            pre = [_dot(row, h, bj) for row, bj in zip(W, b)]
            Jk = [list(row) for row in W] if J is None else [
                [sum((W[r][m] * J[m][c] for m in range(len(J))), arb(0)) for c in range(len(lo))] for r in range(len(W))
            ]
            if k == len(self.Wa) - 1:
                return Jk[0]
            for r, p in enumerate(pre):
                s = _ONE if p > 0 else _ZERO if p <= 0 else _UNIT
                Jk[r] = [s * v for v in Jk[r]]
            J = Jk
            h = [_relu(p) for p in pre]
        raise AssertionError("unreachable")


_ONE, _ZERO = arb(1), arb(0)
_UNIT = arb(fmpq(1, 2), fmpq(1, 2))  # a ball containing [0, 1]


def _dot(row: list[arb], h: list[arb], b: arb) -> arb:
    s = b
    for w, v in zip(row, h):
        s += w * v
    return s


def _relu(v: arb) -> arb:
    if v >= 0:
        return v
    if v <= 0:
        return _ZERO
    return _ZERO.union(v.upper())  # [0, sup v] contains max(v, 0) for every v in the ball


# ---------------------------------------------------------------- the checker ----------------
class Certificate:
    def __init__(self, data: Any) -> None:
        if not isinstance(data, dict):
            raise CheckFailure("structure", "certificate: expected a JSON object")
        self.d = data
        self.net = Net(data.get("network"))
        inputs = self.net.inputs
        self.n = len(data.get("A") or [])
        n, d = self.n, len(inputs)
        if n < 1:
            raise CheckFailure("structure", "A: expected an n x n matrix")
        self.A = mat(data.get("A"), n, n, "A")
        self.B = mat(data.get("B"), n, 1, "B")
        self.K = vec(data.get("K"), n, "K")
        self.P = mat(data.get("P"), n, n, "P")
        self.kappa = num(data.get("kappa"), "kappa")
        ws = data.get("workspace") or {}
        self.lo = vec(ws.get("lower"), d, "workspace.lower")
        self.hi = vec(ws.get("upper"), d, "workspace.upper")
        self.u_bar = num(data.get("u_bar"), "u_bar")
        self.u_scale = num(data.get("u_scale", Q(1)), "u_scale")
        self.eps = num(data.get("epsilon"), "epsilon")
        self.level = num(data.get("level"), "level")
        self.T: list[list[Q]] = []
        for name in inputs:
            if name == "v":
                self.T.append(list(self.K))
            elif name.startswith("z") and name[1:].isdigit() and 1 <= int(name[1:]) <= n:
                self.T.append([Q(int(j == int(name[1:]) - 1)) for j in range(n)])
            else:
                raise CheckFailure("structure", f"network.inputs: '{name}' is not one of z1..z{n}, v")
        self.system = data.get("system")
        if self.system is not None:
            self._load_system()
        if self.u_scale <= 0 or self.u_bar <= 0:
            raise CheckFailure("structure", "u_bar and u_scale must be positive")
        self.beta = self.u_bar / self.u_scale - self.eps

    def _load_system(self) -> None:
        s = self.system
        phi_src = (s.get("maps") or {}).get("phi_u") if isinstance(s, dict) else None
        if not isinstance(phi_src, str):
            raise CheckFailure("structure", "system.maps.phi_u: expected the expression of phi_u")
        names: dict[str, Any] = {}
        for k, v in (s.get("parameters") or {}).items():
            names[k] = ("num", num(v, f"system.parameters.{k}"))
        for name in self.net.inputs:
            names[name] = ("var", name)
        flat = [f"z{i + 1}" for i in range(self.n)] + ["v"]
        for name in flat:
            names.setdefault(name, ("unused", name))
        defs = {k: str(v) for k, v in (s.get("definitions") or {}).items()}
        self.phi = parse_expr(phi_src, names, "system.maps.phi_u", defs)
        if "unused" in repr(self.phi):
            raise CheckFailure("structure", "system.phi_u depends on a flat coordinate the network does not take")
        # the flat dynamics must be the chain of integrators z' = Az + Bv
        n = self.n
        for i in range(n):
            for j in range(n):
                if self.A[i][j] != (1 if j == i + 1 else 0):
                    raise CheckFailure("structure", "A: not the Brunovsky chain of integrators")
            if self.B[i][0] != (1 if i == n - 1 else 0):
                raise CheckFailure("structure", "B: not the Brunovsky input column")

    # -- links -----------------------------------------------------------------------------------
    def check_gain(self) -> None:
        n, P = self.n, self.P
        if any(P[i][j] != P[j][i] for i in range(n) for j in range(n)):
            raise CheckFailure("gain", "P is not symmetric")
        if not psd_pivots(P)[0]:
            raise CheckFailure("gain", "P is not positive definite")
        if self.kappa <= 0:
            raise CheckFailure("gain", "kappa must be positive")
        Acl = [[self.A[i][j] + self.B[i][0] * self.K[j] for j in range(n)] for i in range(n)]
        PA = [[sum((P[i][m] * Acl[m][j] for m in range(n)), Q(0)) for j in range(n)] for i in range(n)]
        S = [[-(PA[j][i] + PA[i][j] + self.kappa * P[i][j]) for j in range(n)] for i in range(n)]
        if not psd_pivots(S)[1]:
            raise CheckFailure("gain", f"decay condition fails: (A+BK)'P + P(A+BK) + {self.kappa} P is not negative semidefinite")
        self.Pinv = inverse(P)

    def check_bound(self) -> None:
        if self.eps < 0:
            raise CheckFailure("bound", "epsilon must be non-negative")
        if self.beta <= 0:
            raise CheckFailure("bound", "epsilon >= u_bar/u_scale: the tightened set is empty")
        if any(l > 0 or h < 0 for l, h in zip(self.lo, self.hi)):
            raise CheckFailure("bound", "the workspace does not contain the origin")
        if self.level < 0:
            raise CheckFailure("bound", "level must be non-negative")

    def target(self, box: list[tuple[Q, Q]], grad: bool) -> tuple[arb, tuple[arb, ...]]:
        nd = len(box)
        if not grad:
            us = constant(self.u_scale)
            return value(self.phi, {n: ball(l, h) for n, (l, h) in zip(self.net.inputs, box)}) / us, ()
        env = {}
        for i, (name, (l, h)) in enumerate(zip(self.net.inputs, box)):
            g = tuple(arb(int(i == j)) for j in range(nd)) if grad else (arb(0),) * nd
            env[name] = (ball(l, h), g)
        v, g = evaluate(self.phi, env, nd)
        us = exact(self.u_scale)
        return v / us, tuple(x / us for x in g)

    def check_epsilon(self) -> int:
        if self.system is None:
            raise CheckFailure("epsilon", "no system definition: epsilon cannot be checked (abstract problem)")
        tree = (self.d.get("proof") or {}).get("epsilon_tree")
        if not isinstance(tree, list):
            raise CheckFailure("epsilon", "proof.epsilon_tree: expected a pre-order list")
        eps_a = exact(self.eps)
        stack = [(list(self.lo), list(self.hi))]
        leaves, pos = 0, 0
        while stack:
            if pos >= len(tree):
                raise CheckFailure("epsilon", "proof.epsilon_tree ends before the box is tiled")
            lo, hi = stack.pop()
            t = tree[pos]
            pos += 1
            if t == -1:
                leaves += 1
                mid = [(a + b) / 2 for a, b in zip(lo, hi)]
                vm, _ = self.target([(m, m) for m in mid], False)
                gm = vm - self.net.forward_arb(mid)
                _, gphi = self.target(list(zip(lo, hi)), True)
                gn = self.net.clarke(lo, hi)
                ub = abs(gm)
                for i in range(len(lo)):
                    ub += abs(gphi[i] - gn[i]) * exact((hi[i] - lo[i]) / 2)
                if not ub <= eps_a:
                    raise CheckFailure("epsilon", f"leaf box {[(float(a), float(b)) for a, b in zip(lo, hi)]}: error enclosure {ub.upper()} exceeds epsilon")
                continue
            if not isinstance(t, Q) or t.denominator != 1 or not 0 <= t < len(lo):
                raise CheckFailure("epsilon", f"proof.epsilon_tree[{pos - 1}]: expected -1 or a split dimension")
            i = int(t)
            m = (lo[i] + hi[i]) / 2
            right = (lo[:], hi[:])
            right[0][i] = m
            hi2 = hi[:]
            hi2[i] = m
            stack.append(right)
            stack.append((lo, hi2))  # left child next (pre-order)
        if pos != len(tree):
            raise CheckFailure("epsilon", "proof.epsilon_tree has entries after the box is tiled")
        return leaves

    def check_faces(self) -> None:
        for i, name in enumerate(self.net.inputs):
            q = quad(self.T[i], self.Pinv)
            for b, side in ((self.hi[i], "upper"), (self.lo[i], "lower")):
                if q > 0 and self.level * q > b * b:
                    raise CheckFailure("faces", f"E(P, level) leaves the workspace through {name} = {b} ({side})")

    def leaf_bound(self, rows: list[tuple[list[Q], Q]], y: Any, where: str) -> Q:
        ys = vec(y, len(rows), where)
        if any(v < 0 for v in ys):
            raise CheckFailure("inclusion", f"{where}: multipliers must be non-negative")
        n = self.n
        g = [sum((yv * r[0][j] for yv, r in zip(ys, rows) if yv), Q(0)) for j in range(n)]
        return -sum((yv * r[1] for yv, r in zip(ys, rows) if yv), Q(0)) - quad(g, self.Pinv) / 4

    def check_inclusion(self) -> int:
        tree = (self.d.get("proof") or {}).get("inclusion_tree")
        if not isinstance(tree, list):
            raise CheckFailure("inclusion", "proof.inclusion_tree: expected a pre-order list")
        n, net = self.n, self.net
        box_rows = []
        for i in range(len(net.inputs)):
            box_rows.append((self.T[i], self.hi[i]))
            box_rows.append(([-v for v in self.T[i]], -self.lo[i]))
        widths = net.hidden
        # layer-1 pre-activations are affine in z: pre_j(z) = (W1_j T) z + b1_j
        pre1 = [([sum((w * self.T[i][c] for i, w in enumerate(row)), Q(0)) for c in range(n)], bj) for row, bj in zip(net.W[0], net.b[0])]
        # stack items: (path rows, fixed {(k, j): active}, pre-order position checked on pop)
        stack: list[tuple[list[tuple[list[Q], Q]], dict[tuple[int, int], bool]]] = [([], {})]
        pos, leaves = 0, 0
        while stack:
            rows, fixed = stack.pop()
            if pos >= len(tree) or not isinstance(tree[pos], dict):
                raise CheckFailure("inclusion", f"proof.inclusion_tree[{pos}]: missing or malformed node")
            node = tree[pos]
            pos += 1
            where = f"proof.inclusion_tree[{pos - 1}]"
            if "split" in node:
                k, j = (int(num(v, where)) for v in node["split"])
                if not (0 <= k < len(widths) and 0 <= j < widths[k]) or (k, j) in fixed:
                    raise CheckFailure("inclusion", f"{where}: bad split neuron {(k, j)}")
                if any((kk, jj) not in fixed for kk in range(k) for jj in range(widths[kk])):
                    raise CheckFailure("inclusion", f"{where}: layer {k} split before layers < {k} are fixed")
                a, alpha = self.preact(pre1, fixed, k, j)
                act = (rows + [([-v for v in a], alpha)], {**fixed, (k, j): True})
                ina = (rows + [(a, -alpha)], {**fixed, (k, j): False})
                stack.append(act)
                stack.append(ina)  # inactive child first in pre-order
                continue
            leaves += 1
            allrows = rows + box_rows
            if "y" in node:
                if self.leaf_bound(allrows, node["y"], f"{where}.y") < self.level:
                    raise CheckFailure("inclusion", f"{where}: leaf bound below the level")
                continue
            if len(fixed) != sum(widths):
                raise CheckFailure("inclusion", f"{where}: a leaf with output rows needs every neuron fixed")
            c, c0 = self.preact(pre1, fixed, len(widths), 0)
            for s, key in ((1, "y+"), (-1, "y-")):
                out = ([-s * v for v in c], s * c0 - self.beta)
                if self.leaf_bound(allrows + [out], node.get(key), f"{where}.{key}") < self.level:
                    raise CheckFailure("inclusion", f"{where}: violation piece (sign {s:+d}) bound below the level")
        if pos != len(tree):
            raise CheckFailure("inclusion", "proof.inclusion_tree has entries after every pattern is covered")
        return leaves

    def preact(self, pre1: list[tuple[list[Q], Q]], fixed: dict[tuple[int, int], bool], k: int, j: int) -> tuple[list[Q], Q]:
        """Affine form (in z) of the pre-activation of neuron j of layer k (k = number of hidden
        layers: the output), valid where the neurons of layers < k have the signs in ``fixed``."""
        cur = pre1
        for layer in range(1, k + 1):
            n = self.n
            post = [(a, b) if fixed[(layer - 1, i)] else ([Q(0)] * n, Q(0)) for i, (a, b) in enumerate(cur)]
            W, b = self.net.W[layer], self.net.b[layer]
            rows_needed = range(len(W)) if layer < k else [j]
            nxt = {}
            for r in rows_needed:
                coef = [sum((W[r][i] * post[i][0][c] for i in range(len(post))), Q(0)) for c in range(n)]
                nxt[r] = (coef, b[r] + sum((W[r][i] * post[i][1] for i in range(len(post))), Q(0)))
            if layer == k:
                return nxt[j]
            cur = [nxt[r] for r in range(len(W))]
        return cur[j]

    def check_witnesses(self) -> None:
        el = self.d.get("epsilon_lower")
        if el is not None and self.system is not None:
            x = vec(el.get("point"), len(self.lo), "epsilon_lower.point")
            if any(not (l <= v <= h) for v, l, h in zip(x, self.lo, self.hi)):
                raise CheckFailure("witnesses", "epsilon_lower.point lies outside the workspace")
            v, _ = self.target([(t, t) for t in x], False)
            err = abs(v - exact(self.net.forward(x)))
            if not err >= exact(num(el.get("value"), "epsilon_lower.value")):
                raise CheckFailure("witnesses", "epsilon_lower.value is not attained at its point")
        lu = self.d.get("level_upper")
        if lu is not None:
            z = vec(lu.get("point"), self.n, "level_upper.point")
            if quad(z, self.P) > num(lu.get("value"), "level_upper.value"):
                raise CheckFailure("witnesses", "level_upper.point has z'Pz above level_upper.value")
            if not self.violates(z):
                raise CheckFailure("witnesses", "level_upper.point does not violate the tightened constraint or leave the workspace")

    def violates(self, z: list[Q]) -> bool:
        """z in the closure of the complement: Tz on or outside the box, or |N(Tz)| >= beta."""
        x = [sum((t * v for t, v in zip(row, z)), Q(0)) for row in self.T]
        if any(v >= h or v <= l for v, l, h in zip(x, self.lo, self.hi)):
            return True
        return abs(self.net.forward(x)) >= self.beta


# ---------------------------------------------------------------- the direct method ----------
class _FlatNames:
    """Stands in for the network of a direct certificate: phi_u may read z1..zn and v = Kz."""

    def __init__(self, n: int) -> None:
        self.inputs = [f"z{i + 1}" for i in range(n)] + ["v"]


class DirectCertificate(Certificate):
    """``"method": "direct"``: E(P, level) ⊆ {z : |phi_u(z, Kz)| <= u_bar}, phi_u defined on it, on
    phi_u alone. Link ``direct``: ``proof.direct_root`` contains E(P, level) (``lower_i <= 0 <= upper_i``,
    both squared ``>= level (P^-1)_ii``); ``proof.direct_tree`` tiles it (pre-order bisection as in
    ``epsilon_tree``, leaves are objects); an ``outside`` leaf's ``z0`` gives the tangent bound
    ``z'Pz >= 2 z0'Pz - z0'Pz0``, whose exact minimum over the box exceeds the level; on an ``inside``
    leaf the natural extension of phi_u(z, Kz) intersected with its mean-value form (forward-mode
    gradient in z, domains checked) lies in [-u_bar, u_bar]."""

    def __init__(self, data: Any) -> None:
        if not isinstance(data, dict):
            raise CheckFailure("structure", "certificate: expected a JSON object")
        self.d, self.n = data, len(data.get("A") or [])
        n = self.n
        if n < 1:
            raise CheckFailure("structure", "A: expected an n x n matrix")
        self.A, self.B = mat(data.get("A"), n, n, "A"), mat(data.get("B"), n, 1, "B")
        self.K, self.P = vec(data.get("K"), n, "K"), mat(data.get("P"), n, n, "P")
        self.kappa, self.u_bar = num(data.get("kappa"), "kappa"), num(data.get("u_bar"), "u_bar")
        self.u_scale = num(data.get("u_scale", Q(1)), "u_scale")
        self.eps, self.level = num(data.get("epsilon"), "epsilon"), num(data.get("level"), "level")
        if self.eps != 0 or data.get("epsilon_lower") is not None or self.u_scale <= 0 or self.u_bar <= 0:
            raise CheckFailure("structure", "a direct certificate has epsilon 0, no epsilon_lower, u_bar and u_scale > 0")
        self.net, self.lo, self.hi, self.system = _FlatNames(n), [], [], data.get("system")  # type: ignore[assignment]
        if self.system is None:
            raise CheckFailure("structure", "a direct certificate needs the system definition")
        self._load_system()
        self.beta = self.u_bar / self.u_scale

    def enclose(self, box: list[tuple[Q, Q]], grad: bool, where: str) -> tuple[arb, tuple[arb, ...]]:
        """phi_u(z, Kz) over the box (v = Kz: exact range, gradient K) and, if ``grad``, its
        z-gradient; a possible domain violation fails the ``direct`` link."""
        n, zero = self.n, (arb(0),) * self.n
        env = {f"z{i + 1}": (ball(l, h), tuple(arb(int(i == j)) for j in range(n)) if grad else zero)
               for i, (l, h) in enumerate(box)}
        v = [sorted((k * l, k * h)) for k, (l, h) in zip(self.K, box)]
        env["v"] = (ball(sum((a for a, _ in v), Q(0)), sum((b for _, b in v), Q(0))), tuple(map(exact, self.K)) if grad else zero)
        try:
            return evaluate(self.phi, env, n)
        except CheckFailure as exc:
            raise CheckFailure("direct", f"{where}: {str(exc).split(': ', 1)[-1]}") from None

    def check_direct(self) -> int:
        proof = self.d.get("proof") or {}
        root, tree, n, ub = proof.get("direct_root") or {}, proof.get("direct_tree"), self.n, exact(self.u_bar)
        lo0, hi0 = vec(root.get("lower"), n, "proof.direct_root.lower"), vec(root.get("upper"), n, "proof.direct_root.upper")
        for i in range(n):
            if not (lo0[i] <= 0 <= hi0[i] and min(lo0[i] ** 2, hi0[i] ** 2) >= self.level * self.Pinv[i][i]):
                raise CheckFailure("direct", f"proof.direct_root does not contain E(P, level) along z{i + 1}")
        if not isinstance(tree, list):
            raise CheckFailure("direct", "proof.direct_tree: expected a pre-order list")
        stack, pos = [(lo0, hi0)], 0
        while stack:
            if pos >= len(tree):
                raise CheckFailure("direct", "proof.direct_tree ends before the root box is tiled")
            (lo, hi), t, where = stack.pop(), tree[pos], f"proof.direct_tree[{pos}]"
            pos += 1
            box = list(zip(lo, hi))
            if isinstance(t, Q) and t.denominator == 1 and 0 <= t < n:
                i = int(t)
                left, right = hi[:], lo[:]
                left[i] = right[i] = (lo[i] + hi[i]) / 2
                stack += [(right, hi), (lo, left)]  # left child next (pre-order)
            elif isinstance(t, dict) and t.get("kind") == "outside":
                z0 = vec(t.get("z0"), n, f"{where}.z0")
                g = [2 * sum((self.P[i][j] * z0[j] for j in range(n)), Q(0)) for i in range(n)]
                low = sum((min(gi * l, gi * h) for gi, (l, h) in zip(g, box)), Q(0)) - quad(z0, self.P)
                if not low > self.level:
                    raise CheckFailure("direct", f"{where}: outside leaf: tangent bound {float(low)} does not exceed the level")
            elif isinstance(t, dict) and t.get("kind") == "inside":
                nat, d = self.enclose(box, True, where)
                if not (nat >= -ub and nat <= ub):  # natural extension too wide: the mean-value form
                    mv, _ = self.enclose([((l + h) / 2,) * 2 for l, h in box], False, where)
                    for di, (l, h) in zip(d, box):
                        mv += di * ball((l - h) / 2, (h - l) / 2)
                    if not ((nat >= -ub or mv >= -ub) and (nat <= ub or mv <= ub)):
                        where += f" (box {[(float(l), float(h)) for l, h in box]})"
                        raise CheckFailure("direct", f"{where}: inside leaf: |phi_u| may exceed u_bar")
            else:
                raise CheckFailure("direct", f"{where}: expected a split dimension or an inside/outside leaf")
        if pos != len(tree):
            raise CheckFailure("direct", "proof.direct_tree has entries after the root box is tiled")
        return sum(1 for t in tree if isinstance(t, dict))

    def violates(self, z: list[Q]) -> bool:
        """|phi_u(z, Kz)| >= u_bar certainly (a point where phi_u may be undefined does not count)."""
        try:
            u, _ = self.enclose([(v, v) for v in z], False, "level_upper.point")
        except CheckFailure:
            return False
        return bool(u >= exact(self.u_bar) or u <= -exact(self.u_bar))


def _check_direct(data: dict[str, Any]) -> dict[str, Any]:
    cert = DirectCertificate(data)
    status = data.get("status")
    if status == "inconclusive":
        return {"status": "inconclusive", "checked": False}
    if status != "verified":
        raise CheckFailure("structure", f"status: a direct certificate is verified or inconclusive, found {status!r}")
    cert.check_gain()
    cert.check_bound()  # the workspace checks are vacuous here: a direct certificate has none
    leaves = cert.check_direct()
    cert.check_witnesses()
    return {"status": "verified", "checked": True, "method": "direct", "direct_leaves": leaves}


def check_certificate(data: Any) -> dict[str, Any]:
    """Check every link; returns a summary, raises :class:`CheckFailure` at the first failing link.

    A ``"refuted"`` certificate is valid when its counterexample re-evaluates as one; an
    ``"inconclusive"`` one has nothing to check and is reported as such. Malformed data that slips
    past the explicit shape checks is reported as a ``structure`` failure, never as valid."""
    saved = ctx.prec
    ctx.prec = PREC
    try:
        return _check(data)
    except CheckFailure:
        raise
    except (TypeError, AttributeError, KeyError, IndexError, ValueError, ZeroDivisionError) as exc:
        raise CheckFailure("structure", f"malformed certificate ({type(exc).__name__}: {exc})") from None
    finally:
        ctx.prec = saved


def _check(data: Any) -> dict[str, Any]:
    if isinstance(data, dict) and data.get("method") == "direct":
        return _check_direct(data)
    cert = Certificate(data)
    status = data.get("status")
    if status == "inconclusive":
        return {"status": "inconclusive", "checked": False}
    if status == "refuted":
        return check_refutation(cert, data.get("counterexample"))
    if status != "verified":
        raise CheckFailure("structure", f"status: expected verified, refuted or inconclusive, found {status!r}")
    cert.check_gain()
    cert.check_bound()
    box_leaves = cert.check_epsilon()
    cert.check_faces()
    tree_leaves = cert.check_inclusion()
    cert.check_witnesses()
    return {"status": "verified", "checked": True, "epsilon_leaves": box_leaves, "inclusion_leaves": tree_leaves}


def check_refutation(cert: Certificate, cx: Any) -> dict[str, Any]:
    if not isinstance(cx, dict) or cx.get("kind") not in ("epsilon", "inclusion"):
        raise CheckFailure("counterexample", "expected {'kind': 'epsilon'|'inclusion', 'point': [...]}")
    if cx["kind"] == "epsilon":
        if cert.system is None:
            raise CheckFailure("counterexample", "an epsilon counterexample needs the system definition")
        x = vec(cx.get("point"), len(cert.lo), "counterexample.point")
        if any(not (l <= v <= h) for v, l, h in zip(x, cert.lo, cert.hi)):
            raise CheckFailure("counterexample", "point outside the workspace")
        v, _ = cert.target([(t, t) for t in x], False)
        if not abs(v - exact(cert.net.forward(x))) > exact(cert.eps):
            raise CheckFailure("counterexample", "the error at the point does not exceed epsilon")
    else:
        cert.check_gain()
        z = vec(cx.get("point"), cert.n, "counterexample.point")
        x = [sum((t * v for t, v in zip(row, z)), Q(0)) for row in cert.T]
        outside = any(v > h or v < l for v, l, h in zip(x, cert.lo, cert.hi))
        if quad(z, cert.P) > cert.level or not (outside or abs(cert.net.forward(x)) > cert.beta):
            raise CheckFailure("counterexample", "the point is not in E(P, level) or satisfies the constraint")
    return {"status": "refuted", "checked": True}
