"""An independent oracle for the claim of a certificate (used by the certificate fuzzer).

It shares no code with :mod:`verify.check` (nor with the producers): it re-reads the JSON text
itself, parses the expressions of the embedded system itself (Python's ``ast``), and evaluates

* exactly, in ``fractions``: the gain (P symmetric positive definite by Sylvester's criterion; the
  decay condition ``-((A+BK)'P + P(A+BK) + kappa P) >= 0`` by all principal minors), the workspace
  faces of the ellipsoid (``sup_E (Tz)_i = sqrt(c t_i'P^-1 t_i)``), the network at a point, ``z'Pz``;
* in float64 (numpy) for searching, then re-evaluated exactly (network, ``z'Pz``) or with mpmath
  at 50 digits (phi_u, the maps) for confirming: the error ``|phi_u/u_scale - N|`` on the workspace
  (random points, corners, witnesses, local maximisation), the inclusion
  ``E(P, c) ⊆ workspace ∩ {|N| <= u_bar/u_scale - epsilon}`` by ray casting from the origin to the
  boundary of ``E`` along many directions (plus a local search over directions for the first
  crossing), ``|phi_u(z, Kz)| <= u_bar`` on ``E`` (direct method and end to end), the witnesses and
  counterexamples, and the system identity ``d/dt phi_x_inv(x) = Az + Bv`` at ``x = phi_x(z)``,
  ``u = phi_u(z, v)`` (directional derivative by mpmath).

A :class:`Finding` is reported only when the oracle is certain beyond floating-point noise: a point
found in floats is re-checked exactly or at 50 digits with a margin; anything closer to the edge is
"undecided" and reported as nothing. A sampling oracle cannot prove a claim: "no finding" means
"not found false", never "true".

Finding kinds: ``claim`` (the mathematical claim is false), ``witness`` (epsilon_lower,
level_upper or a counterexample does not witness what it says), ``level-zero`` (a ``claim``
finding on a certificate with level 0), ``identity`` (the embedded f, g, phi_x, phi_x_inv, phi_u,
u_e do not form a linearisation of the dynamics), ``duplicate`` (a value written twice disagrees),
``schema`` (a required key is missing, an unknown key is present, a name is defined twice);
and one observation that is not a false claim: ``refuted-unchecked`` (a ``"refuted"`` certificate
whose embedded maps do not linearise the dynamics, or whose ``proof``, ``epsilon_lower`` or
``level_upper`` hold unknown keys: its counterexample depends on none of them).
"""

from __future__ import annotations

import ast
import itertools
import json
import math
import re
import zlib
from dataclasses import dataclass
from fractions import Fraction as F
from typing import Any, Callable

import mpmath
import numpy as np

#: Decimal digits of the mpmath confirmations.
DPS = 50
#: Relative margin a confirmed violation must clear at DPS digits (far above the rounding error).
MP_MARGIN = mpmath.mpf(10) ** -30
#: Size limits beyond which the oracle declines to judge (the kernel must refuse such input anyway).
MAX_EXPR_CHARS = 20_000
MAX_EXPR_DEPTH = 200
MAX_POWER = 200
MAX_EXPONENT = 2_000
MAX_DIM = 6


@dataclass(frozen=True)
class Finding:
    kind: str
    message: str

    def __str__(self) -> str:
        return f"[{self.kind}] {self.message}"


class Malformed(Exception):
    """A field the claim needs cannot be read: the claim is meaningless, so accepting it is wrong."""

    def __init__(self, message: str, kind: str = "claim") -> None:
        super().__init__(message)
        self.kind = kind


class Undecidable(Exception):
    """Outside what the oracle evaluates (too large, ambiguous, too close to call): no verdict."""


class _Huge:
    """A JSON number whose exponent is beyond :data:`MAX_EXPONENT` (the oracle declines it)."""

    def __init__(self, text: str) -> None:
        self.text = text


_DEC = re.compile(r"\s*[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE]([+-]?\d+))?\s*\Z")
_RAT = re.compile(r"\s*[+-]?\d+/\d+\s*\Z")


def _json_num(text: str) -> F | _Huge:
    m = _DEC.match(text)
    if m and m.group(1) is not None and abs(int(m.group(1))) > MAX_EXPONENT:
        return _Huge(text)
    return F(text)


def parse(text: str) -> Any:
    """The certificate text with every JSON number as the exact Fraction it spells."""
    return json.loads(text, parse_float=_json_num, parse_int=_json_num)


def qnum(x: Any, where: str) -> F:
    """An exact number: a JSON number, a decimal string or a ``"p/q"`` string."""
    if isinstance(x, bool):
        raise Malformed(f"{where}: a boolean is not a number")
    if isinstance(x, F):
        return x
    if isinstance(x, _Huge):
        raise Undecidable(f"{where}: exponent too large for the oracle")
    if isinstance(x, str):
        m = _DEC.match(x)
        if m:
            if m.group(1) is not None and abs(int(m.group(1))) > MAX_EXPONENT:
                raise Undecidable(f"{where}: exponent too large for the oracle")
            return F(x.strip())
        if _RAT.match(x):
            p, q = x.strip().split("/")
            if int(q) == 0:
                raise Malformed(f"{where}: zero denominator")
            return F(int(p), int(q))
    raise Malformed(f"{where}: expected a number, found {type(x).__name__}")


def qvec(x: Any, n: int | None, where: str) -> list[F]:
    if not isinstance(x, list) or (n is not None and len(x) != n):
        raise Malformed(f"{where}: expected a list of {n} numbers")
    return [qnum(v, f"{where}[{i}]") for i, v in enumerate(x)]


def qmat(x: Any, r: int, c: int, where: str) -> list[list[F]]:
    if not isinstance(x, list) or len(x) != r:
        raise Malformed(f"{where}: expected {r} rows")
    return [qvec(row, c, f"{where}[{i}]") for i, row in enumerate(x)]


def _float(q: F) -> float:
    try:
        return float(q)
    except OverflowError:
        return math.inf if q > 0 else -math.inf


def _mp(q: F) -> mpmath.mpf:
    return mpmath.mpf(q.numerator) / q.denominator


# ------------------------------------------------------------------ exact linear algebra ----------
def det(M: list[list[F]]) -> F:
    A = [row[:] for row in M]
    n, d = len(A), F(1)
    for c in range(n):
        p = next((r for r in range(c, n) if A[r][c] != 0), None)
        if p is None:
            return F(0)
        if p != c:
            A[c], A[p] = A[p], A[c]
            d = -d
        d *= A[c][c]
        for r in range(c + 1, n):
            f = A[r][c] / A[c][c]
            if f:
                A[r] = [a - f * b for a, b in zip(A[r], A[c])]
    return d


def positive_definite(M: list[list[F]]) -> bool:
    """Sylvester's criterion (M symmetric): every leading principal minor > 0."""
    return all(det([row[:k] for row in M[:k]]) > 0 for k in range(1, len(M) + 1))


def positive_semidefinite(M: list[list[F]]) -> bool:
    """M symmetric: every principal minor >= 0."""
    n = len(M)
    for k in range(1, n + 1):
        for idx in itertools.combinations(range(n), k):
            if det([[M[i][j] for j in idx] for i in idx]) < 0:
                return False
    return True


def solve_inverse(M: list[list[F]]) -> list[list[F]]:
    n = len(M)
    A = [row[:] + [F(int(i == j)) for j in range(n)] for i, row in enumerate(M)]
    for c in range(n):
        p = next(r for r in range(c, n) if A[r][c] != 0)
        A[c], A[p] = A[p], A[c]
        A[c] = [v / A[c][c] for v in A[c]]
        for r in range(n):
            if r != c and A[r][c]:
                f = A[r][c]
                A[r] = [a - f * b for a, b in zip(A[r], A[c])]
    return [row[n:] for row in A]


def qform(z: list[F], M: list[list[F]]) -> F:
    return sum((z[i] * M[i][j] * z[j] for i in range(len(z)) for j in range(len(z))), F(0))


# ------------------------------------------------------------------ expressions -------------------
_FUNCS = ("sin", "cos", "tan", "asin", "acos", "atan", "sqrt", "exp", "log", "sec")


class Undefined(Exception):
    """The expression is certainly undefined at the point (outside a function's domain)."""


class Scope:
    """Names an expression may use: variables, parameters (exact numbers), named definitions."""

    def __init__(self, variables: list[str], params: dict[str, F], defs: dict[str, str],
                 notes: list[Finding]) -> None:
        self.variables, self.params, self.defs = set(variables), params, defs
        self.notes = notes
        self._memo: dict[str, Any] = {}

    def compile(self, src: Any, where: str, _active: tuple[str, ...] = ()) -> Any:
        if not isinstance(src, str):
            raise Malformed(f"{where}: expected an expression string")
        if len(src) > MAX_EXPR_CHARS:
            raise Undecidable(f"{where}: expression too long for the oracle")
        try:
            tree = ast.parse(src.strip(), mode="eval").body
        except SyntaxError:
            raise Malformed(f"{where}: cannot parse {src[:40]!r}") from None
        except (RecursionError, MemoryError, ValueError):
            raise Undecidable(f"{where}: expression too deep for the oracle") from None

        def go(e: ast.AST, depth: int) -> Any:
            if depth > MAX_EXPR_DEPTH:
                raise Undecidable(f"{where}: expression too deep for the oracle")
            if isinstance(e, ast.Constant) and type(e.value) in (int, float):
                return ("num", F(ast.get_source_segment(src.strip(), e) or repr(e.value)))
            if isinstance(e, ast.Name):
                return self.name(e.id, where, _active)
            if isinstance(e, ast.UnaryOp) and isinstance(e.op, (ast.USub, ast.UAdd)):
                inner = go(e.operand, depth + 1)
                return ("neg", inner) if isinstance(e.op, ast.USub) else inner
            if isinstance(e, ast.BinOp):
                if isinstance(e.op, ast.Pow):
                    k = e.right
                    if not (isinstance(k, ast.Constant) and type(k.value) is int and k.value >= 0):
                        raise Malformed(f"{where}: only non-negative integer powers")
                    if k.value > MAX_POWER:
                        raise Undecidable(f"{where}: power too large for the oracle")
                    return ("pow", go(e.left, depth + 1), k.value)
                ops = {ast.Add: "add", ast.Sub: "sub", ast.Mult: "mul", ast.Div: "div"}
                if type(e.op) in ops:
                    return (ops[type(e.op)], go(e.left, depth + 1), go(e.right, depth + 1))
            if (isinstance(e, ast.Call) and isinstance(e.func, ast.Name) and e.func.id in _FUNCS
                    and len(e.args) == 1 and not e.keywords):
                return ("call", e.func.id, go(e.args[0], depth + 1))
            raise Malformed(f"{where}: unsupported syntax in {src[:40]!r}")

        try:
            return go(tree, 0)
        except RecursionError:
            raise Undecidable(f"{where}: expression too deep for the oracle") from None

    def name(self, name: str, where: str, active: tuple[str, ...]) -> Any:
        kinds = [name in self.variables, name in self.params, name in self.defs]
        if sum(kinds) > 1:
            self.notes.append(Finding("schema", f"{where}: name {name!r} is defined more than once"))
        if name in self.variables:
            return ("var", name)
        if name in self.params:
            return ("num", self.params[name])
        if name in self.defs:
            if name in active:
                raise Malformed(f"{where}: definition {name!r} refers to itself")
            if name not in self._memo:
                self._memo[name] = self.compile(self.defs[name], f"system.definitions.{name}", active + (name,))
            return self._memo[name]
        raise Malformed(f"{where}: unknown name {name!r}")


def uses(e: Any) -> set[str]:
    if e[0] == "var":
        return {e[1]}
    if e[0] == "num":
        return set()
    return set().union(*(uses(x) for x in e[1:] if isinstance(x, tuple)))


def ev_np(e: Any, env: dict[str, np.ndarray]) -> np.ndarray:
    """Float evaluation (nan or inf where undefined); call inside ``np.errstate(all="ignore")``."""
    tag = e[0]
    if tag == "num":
        return np.float64(_float(e[1]))
    if tag == "var":
        return env[e[1]]
    if tag == "neg":
        return -ev_np(e[1], env)
    if tag == "pow":
        return ev_np(e[1], env) ** e[2]
    if tag == "call":
        a = ev_np(e[2], env)
        f = e[1]
        if f == "sec":
            return 1.0 / np.cos(a)
        if f in ("asin", "acos"):
            return np.where(np.abs(a) <= 1, getattr(np, "arc" + f[1:])(np.clip(a, -1, 1)), np.nan)
        if f == "atan":
            return np.arctan(a)
        if f == "sqrt":
            return np.where(a >= 0, np.sqrt(np.abs(a)), np.nan)
        if f == "log":
            return np.where(a > 0, np.log(np.abs(a) + (a == 0)), np.nan)
        return getattr(np, f)(a)
    a, b = ev_np(e[1], env), ev_np(e[2], env)
    if tag == "add":
        return a + b
    if tag == "sub":
        return a - b
    if tag == "mul":
        return a * b
    return np.where(b != 0, a / np.where(b != 0, b, 1.0), np.nan)


def ev_mp(e: Any, env: dict[str, mpmath.mpf]) -> mpmath.mpf:
    """50-digit evaluation; raises :class:`Undefined` only where the point is certainly outside a
    domain (by more than the margin) and :class:`Undecidable` where it is too close to tell."""
    tag = e[0]
    if tag == "num":
        return _mp(e[1])
    if tag == "var":
        return env[e[1]]
    if tag == "neg":
        return -ev_mp(e[1], env)
    if tag == "pow":
        return ev_mp(e[1], env) ** e[2]
    if tag == "call":
        a = ev_mp(e[2], env)
        f = e[1]
        if not mpmath.isfinite(a):
            raise Undecidable("non-finite argument")
        tol = MP_MARGIN * (1 + abs(a))
        if f in ("asin", "acos"):
            if abs(a) > 1 + tol:
                raise Undefined(f"{f} of {mpmath.nstr(a, 8)}")
            if abs(a) > 1:
                raise Undecidable(f"{f} at the edge of its domain")
            return getattr(mpmath, f)(a)
        if f == "sqrt":
            if a < -tol:
                raise Undefined(f"sqrt of {mpmath.nstr(a, 8)}")
            if a < 0:
                raise Undecidable("sqrt at the edge of its domain")
            return mpmath.sqrt(a)
        if f == "log":
            if a < -tol or a == 0:
                raise Undefined(f"log of {mpmath.nstr(a, 8)}")
            if a <= tol:
                raise Undecidable("log at the edge of its domain")
            return mpmath.log(a)
        if f in ("tan", "sec"):
            c = mpmath.cos(a)
            if abs(c) <= MP_MARGIN:
                raise Undecidable("cos near 0")
            return mpmath.tan(a) if f == "tan" else 1 / c
        if f == "exp" and a > 10_000:
            raise Undecidable("exp overflow")
        return getattr(mpmath, f)(a)
    a, b = ev_mp(e[1], env), ev_mp(e[2], env)
    if tag == "add":
        return a + b
    if tag == "sub":
        return a - b
    if tag == "mul":
        return a * b
    if b == 0:
        raise Undefined("division by zero")
    if abs(b) <= MP_MARGIN * (1 + abs(a)):
        raise Undecidable("division by a number near zero")
    return a / b


# ------------------------------------------------------------------ the network -------------------
class Network:
    def __init__(self, d: Any) -> None:
        if not isinstance(d, dict) or not isinstance(d.get("inputs"), list) or not isinstance(d.get("layers"), list):
            raise Malformed("network: expected inputs and layers")
        if not all(isinstance(s, str) for s in d["inputs"]) or not d["layers"]:
            raise Malformed("network: inputs must be names, layers non-empty")
        self.inputs: list[str] = list(d["inputs"])
        if len(set(self.inputs)) != len(self.inputs):
            raise Malformed("network.inputs: a name appears twice")
        self.W: list[list[list[F]]] = []
        self.b: list[list[F]] = []
        fan = len(self.inputs)
        for k, layer in enumerate(d["layers"]):
            if not isinstance(layer, dict) or not isinstance(layer.get("weight"), list) or not layer["weight"]:
                raise Malformed(f"network.layers[{k}]: expected weight and bias")
            rows = len(layer["weight"])
            self.W.append(qmat(layer["weight"], rows, fan, f"network.layers[{k}].weight"))
            self.b.append(qvec(layer.get("bias"), rows, f"network.layers[{k}].bias"))
            fan = rows
        if fan != 1:
            raise Malformed("network: the last layer must have one output")
        self.Wf = [np.array([[_float(v) for v in row] for row in W]) for W in self.W]
        self.bf = [np.array([_float(v) for v in b]) for b in self.b]

    def forward(self, x: list[F]) -> F:
        h = x
        for k, (W, b) in enumerate(zip(self.W, self.b)):
            h = [sum((w * v for w, v in zip(row, h)), bj) for row, bj in zip(W, b)]
            if k < len(self.W) - 1:
                h = [max(v, F(0)) for v in h]
        return h[0]

    def forward_np(self, X: np.ndarray) -> np.ndarray:
        h = X
        for k, (W, b) in enumerate(zip(self.Wf, self.bf)):
            h = h @ W.T + b
            if k < len(self.Wf) - 1:
                h = np.maximum(h, 0.0)
        return h[:, 0]


# ------------------------------------------------------------------ reading the claim -------------
class Claim:
    """The parts of a certificate that its claim is made of, read exactly."""

    def __init__(self, data: Any, notes: list[Finding]) -> None:
        if not isinstance(data, dict):
            raise Malformed("certificate: expected an object")
        self.d, self.notes = data, notes
        self.direct = data.get("method") == "direct"
        A = data.get("A")
        if not isinstance(A, list) or not 1 <= len(A) <= MAX_DIM:
            raise Malformed("A: expected an n x n matrix")
        n = self.n = len(A)
        self.A = qmat(A, n, n, "A")
        self.B = qmat(data.get("B"), n, 1, "B")
        self.K = qvec(data.get("K"), n, "K")
        self.P = qmat(data.get("P"), n, n, "P")
        self.kappa = qnum(data.get("kappa"), "kappa")
        self.level = qnum(data.get("level"), "level")
        self.u_bar = qnum(data.get("u_bar"), "u_bar")
        if "u_scale" not in data:
            notes.append(Finding("schema", "u_scale: required key missing"))
        self.u_scale = qnum(data.get("u_scale", "1"), "u_scale")
        self.eps = qnum(data.get("epsilon"), "epsilon")
        if self.u_scale == 0:
            raise Malformed("u_scale: zero")
        self.Pf = np.array([[_float(v) for v in row] for row in self.P])
        self.Kf = np.array([_float(v) for v in self.K])
        self.system = data.get("system")
        self.params: dict[str, F] = {}
        self.defs: dict[str, str] = {}
        if self.system is not None:
            if not isinstance(self.system, dict):
                raise Malformed("system: expected an object")
            ps = self.system.get("parameters") or {}
            ds = self.system.get("definitions") or {}
            if not isinstance(ps, dict) or not isinstance(ds, dict):
                raise Malformed("system.parameters / definitions: expected objects")
            self.params = {str(k): qnum(v, f"system.parameters.{k}") for k, v in ps.items()}
            for k, v in ds.items():
                if not isinstance(v, str):
                    raise Malformed(f"system.definitions.{k}: expected an expression")
                self.defs[str(k)] = v
        self.flat = [f"z{i + 1}" for i in range(n)]
        if self.direct:
            self.inputs = self.flat + ["v"]
            self.net = None
        else:
            self.net = Network(data.get("network"))
            self.inputs = self.net.inputs
            ws = data.get("workspace")
            if not isinstance(ws, dict):
                raise Malformed("workspace: expected an object")
            d = len(self.inputs)
            self.lo = qvec(ws.get("lower"), d, "workspace.lower")
            self.hi = qvec(ws.get("upper"), d, "workspace.upper")
            if any(l > h for l, h in zip(self.lo, self.hi)):
                raise Malformed("workspace: a lower bound above its upper bound")
            self.T: list[list[F]] = []
            for name in self.inputs:
                if name == "v":
                    self.T.append(list(self.K))
                elif re.fullmatch(r"z[1-9]\d*", name) and int(name[1:]) <= n:
                    self.T.append([F(int(j == int(name[1:]) - 1)) for j in range(n)])
                else:
                    raise Malformed(f"network.inputs: {name!r} is not one of z1..z{n}, v")
            self.Tf = np.array([[_float(v) for v in row] for row in self.T])
            self.lof = np.array([_float(v) for v in self.lo])
            self.hif = np.array([_float(v) for v in self.hi])
        self.beta = self.u_bar / self.u_scale - self.eps
        self.phi = None
        if self.system is not None:
            maps = self.system.get("maps")
            if not isinstance(maps, dict):
                raise Malformed("system.maps: expected an object")
            scope = Scope(list(self.inputs), self.params, self.defs, notes)
            self.phi = scope.compile(maps.get("phi_u"), "system.maps.phi_u")
            extra = uses(self.phi) - set(self.inputs)
            if extra:
                raise Malformed(f"system.maps.phi_u: uses {sorted(extra)}, not inputs of the network")

    # -- helpers ---------------------------------------------------------------------------------
    def phi_np(self, X: np.ndarray) -> np.ndarray:
        """phi_u at rows of X (network-input coordinates; for the direct method (z, v))."""
        env = {name: X[:, i] for i, name in enumerate(self.inputs)}
        with np.errstate(all="ignore"):
            out = ev_np(self.phi, env)
        return np.broadcast_to(np.asarray(out, dtype=float), (X.shape[0],)).copy()

    def phi_mp(self, x: list[F]) -> mpmath.mpf:
        with mpmath.workdps(DPS):
            return ev_mp(self.phi, {name: _mp(v) for name, v in zip(self.inputs, x)})

    def Tz(self, z: list[F]) -> list[F]:
        return [sum((t * v for t, v in zip(row, z)), F(0)) for row in self.T]


def _rng(text: str) -> np.random.Generator:
    return np.random.default_rng(zlib.crc32(text.encode("utf-8", "replace")))


def _unit_p(D: np.ndarray, Pf: np.ndarray) -> np.ndarray:
    """Rows scaled so that d'Pd = 1 (rows with d'Pd <= 0 are dropped)."""
    q = np.einsum("ij,jk,ik->i", D, Pf, D)
    ok = np.isfinite(q) & (q > 0)
    return D[ok] / np.sqrt(q[ok])[:, None]


def crossing(R: np.ndarray, viol: Callable[[np.ndarray], np.ndarray], tmax: float,
             steps: int = 40, bisect: int = 36) -> np.ndarray:
    """For each ray z = t r (t > 0): a t at which ``viol`` turns positive (the first one on a grid of
    ``steps`` points up to ``tmax``, refined by bisection), inf where the grid finds none. A nan of
    ``viol`` counts as a violation."""
    m, n = R.shape
    if m == 0:
        return np.zeros(0)
    ts = np.linspace(0.0, tmax, steps + 1)[1:]
    V = viol((R[:, None, :] * ts[None, :, None]).reshape(-1, n)).reshape(m, steps)
    bad = ~(V <= 0)
    has = bad.any(axis=1)
    first = np.argmax(bad, axis=1)
    lo = np.where(first > 0, ts[np.maximum(first - 1, 0)], 0.0)
    hi = ts[first]
    for _ in range(bisect):
        mid = 0.5 * (lo + hi)
        b = ~(viol(R * mid[:, None]) <= 0)
        hi = np.where(b, mid, hi)
        lo = np.where(b, lo, mid)
    return np.where(has, hi, np.inf)


def search_rays(Pf: np.ndarray, c: float, viol: Callable[[np.ndarray], np.ndarray], hints: list[np.ndarray],
                rng: np.random.Generator, *, rays: int = 384, starts: int = 3, iters: int = 30) -> tuple[float, np.ndarray]:
    """The smallest scale s found at which a ray of E(P, c) (boundary at s = 1) meets a violation,
    with its boundary point: random directions, the coordinate axes, the hints, then a local search
    over directions from the best few. ``s < 1`` means a violating point inside E."""
    n = Pf.shape[0]
    D = [rng.normal(size=(rays, n)), np.eye(n), -np.eye(n)]
    D += [np.asarray(h, dtype=float).reshape(1, n) for h in hints if np.all(np.isfinite(h)) and np.any(h)]
    U = _unit_p(np.vstack(D), Pf) * math.sqrt(c)
    if len(U) == 0:
        return math.inf, np.zeros(n)
    s = crossing(U, viol, 2.0)
    order = np.argsort(s)[:starts]
    best_s, best_r = float(s[order[0]]), U[order[0]]
    for k in order:
        cur_s, cur = float(s[k]), U[k]
        sigma = 0.05
        for _ in range(iters):
            cand = _unit_p(cur + sigma * rng.normal(size=(12, n)) * np.linalg.norm(cur), Pf) * math.sqrt(c)
            cs = crossing(cand, viol, min(2.0, 1.5 * cur_s) if math.isfinite(cur_s) else 2.0, steps=16, bisect=30)
            j = int(np.argmin(cs)) if len(cs) else 0
            if len(cs) and cs[j] < cur_s:
                cur_s, cur = float(cs[j]), cand[j]
            else:
                sigma *= 0.5
                if sigma < 1e-9:
                    break
        if cur_s < best_s:
            best_s, best_r = cur_s, cur
    return best_s, best_r


def _rational(z: np.ndarray) -> list[F]:
    return [F(float(v)) for v in z]


# ------------------------------------------------------------------ the judge ---------------------
def judge(text: str, kernel_status: str, reference: dict[str, Any] | None = None,
          known_keys: set[str] | None = None) -> list[Finding]:
    """Certain findings against the claim of the certificate ``text``, which the kernel accepted
    with ``kernel_status`` (``"verified"`` or ``"refuted"``). ``reference`` is the unmutated
    certificate (its witness points are used as search hints only); ``known_keys`` the normalised
    key paths of genuine certificates (for the unknown-key rule)."""
    data = parse(text)
    notes: list[Finding] = []
    found: list[Finding] = []
    rng = _rng(text)
    try:
        cl = Claim(data, notes)
        if kernel_status == "verified":
            found += (_verified_direct if cl.direct else _verified_network)(cl, reference, rng)
        elif kernel_status == "refuted":
            found += _refuted(cl)
        if cl.system is not None:
            ident = _identity(cl, rng)
            if kernel_status == "refuted":  # a refutation does not rest on the maps: an observation
                ident = [Finding("refuted-unchecked", f.message) if f.kind == "identity" else f for f in ident]
            found += ident
    except Malformed as exc:
        found.append(Finding(exc.kind, f"accepted, but the claim cannot be read: {exc}"))
    except Undecidable:
        pass
    if isinstance(data, dict):
        found += _duplicates(data)
        for f in _schema(data, known_keys):
            # a refutation uses neither the proof nor the witnesses: what they hold is an observation
            refuted_proof = kernel_status == "refuted" and f.message.startswith(("proof.", "epsilon_lower.", "level_upper."))
            found.append(Finding("refuted-unchecked", f.message) if refuted_proof else f)
    if isinstance(data, dict) and isinstance(data.get("status"), str) and data["status"] != kernel_status:
        found.append(Finding("claim", f"the kernel says {kernel_status!r} for a certificate whose status is {data['status']!r}"))
    try:
        zero = isinstance(data, dict) and qnum(data.get("level"), "level") == 0
    except (Malformed, Undecidable):
        zero = False
    if zero:
        found = [Finding("level-zero", f.message) if f.kind == "claim" else f for f in found]
    out, seen = [], set()
    for f in found + notes:
        if (f.kind, f.message) not in seen:
            seen.add((f.kind, f.message))
            out.append(f)
    return out


def _gain(cl: Claim) -> list[Finding]:
    n, P = cl.n, cl.P
    if any(P[i][j] != P[j][i] for i in range(n) for j in range(n)):
        return [Finding("claim", "P is not symmetric")]
    if not positive_definite(P):
        return [Finding("claim", "P is not positive definite (Sylvester)")]
    out = []
    if cl.kappa <= 0:
        out.append(Finding("claim", f"kappa = {cl.kappa} is not a positive decay rate"))
    Acl = [[cl.A[i][j] + cl.B[i][0] * cl.K[j] for j in range(n)] for i in range(n)]
    PA = [[sum((P[i][m] * Acl[m][j] for m in range(n)), F(0)) for j in range(n)] for i in range(n)]
    S = [[-(PA[j][i] + PA[i][j] + cl.kappa * P[i][j]) for j in range(n)] for i in range(n)]
    if not positive_semidefinite(S):
        out.append(Finding("claim", "decay condition fails: (A+BK)'P + P(A+BK) + kappa P has a positive principal minor pattern"))
    return out


def _hints_z(cl: Claim, reference: dict[str, Any] | None) -> list[np.ndarray]:
    pts = []
    for src in (cl.d, reference or {}):
        for key in ("level_upper", "counterexample"):
            w = src.get(key) if isinstance(src, dict) else None
            if isinstance(w, dict) and isinstance(w.get("point"), list) and len(w["point"]) == cl.n:
                try:
                    pts.append(np.array([_float(qnum(v, key)) for v in w["point"]]))
                except (Malformed, Undecidable):
                    pass
    return pts


def _verified_network(cl: Claim, reference: dict[str, Any] | None, rng: np.random.Generator) -> list[Finding]:
    return _network_claim(cl, reference, rng) + _witnesses_network(cl)


def _network_claim(cl: Claim, reference: dict[str, Any] | None, rng: np.random.Generator) -> list[Finding]:
    out = _gain(cl)
    if any("symmetric" in f.message or "definite" in f.message for f in out):
        return out
    c = cl.level
    # the origin: E(P, c) contains it for every c >= 0
    zero = [F(0)] * cl.n
    if c >= 0:
        x0 = cl.Tz(zero)
        if any(not (l <= v <= h) for v, l, h in zip(x0, cl.lo, cl.hi)):
            out.append(Finding("claim", "the workspace does not contain the origin, which lies in E(P, level)"))
        elif abs(cl.net.forward(x0)) > cl.beta:
            out.append(Finding("claim", f"|N(0)| = {float(abs(cl.net.forward(x0))):.6g} exceeds u_bar/u_scale - epsilon = {float(cl.beta):.6g}; the origin lies in E(P, level)"))
    if cl.phi is not None:
        out += _epsilon(cl, reference, rng)
    if c <= 0:
        return out
    # the workspace faces, exactly: sup over E of (Tz)_i = sqrt(c t_i' P^-1 t_i)
    Pinv = solve_inverse(cl.P)
    for i, name in enumerate(cl.inputs):
        q = qform(cl.T[i], Pinv)
        for b, side in ((cl.hi[i], "upper"), (cl.lo[i], "lower")):
            if (side == "upper" and b < 0) or (side == "lower" and b > 0) or c * q > b * b:
                out.append(Finding("claim", f"E(P, level) leaves the workspace through {name} = {b} ({side}): level*t'P^-1t = {float(c * q):.6g} > {float(b * b):.6g}"))
    # ray casting: the tightened constraint and the box on E
    Tf, lof, hif, beta = cl.Tf, cl.lof, cl.hif, _float(cl.beta)

    def viol(Z: np.ndarray) -> np.ndarray:
        X = Z @ Tf.T
        with np.errstate(all="ignore"):
            box = np.max(np.maximum(X - hif, lof - X), axis=1)
            return np.maximum(box, np.abs(cl.net.forward_np(X)) - beta)

    cf = _float(c)
    if not (math.isfinite(cf) and cf > 0 and np.all(np.isfinite(cl.Pf))):
        return out
    s, r = search_rays(cl.Pf, cf, viol, _hints_z(cl, reference), rng)
    if s < 1:
        hit = _confirm_network_point(cl, r, s)
        if hit:
            out.append(Finding("claim", hit))
    if cl.phi is not None:
        out += _end_to_end(cl, rng, lambda Z: cl.phi_np(Z @ Tf.T), lambda z: cl.phi_mp(cl.Tz(z)))
    return out


def _confirm_network_point(cl: Claim, r: np.ndarray, s: float) -> str | None:
    for delta in (1e-12, 1e-10, 1e-8, 1e-6, 1e-4, 1e-2):
        t = s * (1 + delta)
        if t >= 1:
            break
        z = _rational(r * t)
        if qform(z, cl.P) > cl.level:
            continue
        x = cl.Tz(z)
        outside = [f"{nm} = {float(v):.6g}" for nm, v, l, h in zip(cl.inputs, x, cl.lo, cl.hi) if v > h or v < l]
        nz = cl.net.forward(x)
        if outside or abs(nz) > cl.beta:
            why = f"outside the workspace ({', '.join(outside)})" if outside else f"|N| = {float(abs(nz)):.9g} > {float(cl.beta):.9g}"
            return (f"the point z = {[float(v) for v in z]} has z'Pz = {float(qform(z, cl.P)):.9g} <= level "
                    f"{float(cl.level):.9g} and is {why}")
    return None


def _box_points(cl: Claim, rng: np.random.Generator, hints: list[np.ndarray], count: int = 2048) -> np.ndarray:
    lo, hi = cl.lof, cl.hif
    d = len(lo)
    corners = np.array(list(itertools.product(*zip(lo, hi))))
    faces = []
    mid = 0.5 * (lo + hi)
    for i in range(d):
        for b in (lo[i], hi[i]):
            p = mid.copy()
            p[i] = b
            faces.append(p)
    pts = [rng.uniform(lo, hi, size=(count, d)), corners, np.array(faces), mid[None, :]]
    pts += [np.clip(h, lo, hi)[None, :] for h in hints if h.shape == (d,) and np.all(np.isfinite(h))]
    return np.vstack(pts)


def _epsilon_hints(cl: Claim, reference: dict[str, Any] | None) -> list[np.ndarray]:
    pts = []
    for src in (cl.d, reference or {}):
        for key in ("epsilon_lower", "counterexample"):
            w = src.get(key) if isinstance(src, dict) else None
            if isinstance(w, dict) and isinstance(w.get("point"), list):
                try:
                    pts.append(np.array([_float(qnum(v, key)) for v in w["point"]]))
                except (Malformed, Undecidable):
                    pass
    return pts


def _clamp(x: list[F], lo: list[F], hi: list[F]) -> list[F]:
    return [min(max(v, l), h) for v, l, h in zip(x, lo, hi)]


def _epsilon(cl: Claim, reference: dict[str, Any] | None, rng: np.random.Generator) -> list[Finding]:
    """sup over the workspace of |phi_u/u_scale - N| <= epsilon, and phi_u defined there."""
    if not (np.all(np.isfinite(cl.lof)) and np.all(np.isfinite(cl.hif))):
        return []
    us = _float(cl.u_scale)
    X = _box_points(cl, rng, _epsilon_hints(cl, reference))

    def err(X: np.ndarray) -> np.ndarray:
        with np.errstate(all="ignore"):
            return np.abs(cl.phi_np(X) / us - cl.net.forward_np(X))

    E = err(X)
    E = np.where(np.isfinite(E), E, np.inf)
    order = list(np.argsort(-E)[:3])
    lo, hi, w = cl.lof, cl.hif, cl.hif - cl.lof
    cands = [X[k] for k in order]
    for k in order[:2]:
        cur, cur_e, sigma = X[k], E[k], 0.05
        if not math.isfinite(cur_e):
            continue
        for _ in range(25):
            C = np.clip(cur + sigma * w * rng.normal(size=(12, len(lo))), lo, hi)
            ce = err(C)
            j = int(np.nanargmax(np.where(np.isfinite(ce), ce, -1)))
            if ce[j] > cur_e:
                cur, cur_e = C[j], ce[j]
            else:
                sigma *= 0.5
        cands.append(cur)
    for x in cands:
        xq = _clamp(_rational(x), cl.lo, cl.hi)
        try:
            with mpmath.workdps(DPS):
                e = abs(cl.phi_mp(xq) / _mp(cl.u_scale) - _mp(cl.net.forward(xq)))
                if e > _mp(cl.eps) + MP_MARGIN * (1 + abs(_mp(cl.eps))):
                    return [Finding("claim", f"at the workspace point {[float(v) for v in xq]} the error "
                                             f"|phi_u/u_scale - N| = {mpmath.nstr(e, 12)} exceeds epsilon {float(cl.eps):.12g}")]
        except Undefined as exc:
            return [Finding("claim", f"phi_u is undefined at the workspace point {[float(v) for v in xq]} ({exc})")]
        except Undecidable:
            continue
    return []


def _e2e_points(cl: Claim, rng: np.random.Generator, count: int = 256) -> np.ndarray:
    c = _float(cl.level)
    U = _unit_p(rng.normal(size=(count, cl.n)), cl.Pf) * math.sqrt(c)
    radii = rng.uniform(0, 1, size=(len(U), 1)) ** (1 / cl.n)
    return np.vstack([U * radii, U * (1 - 1e-9)])


def _end_to_end(cl: Claim, rng: np.random.Generator, phi_z: Callable[[np.ndarray], np.ndarray],
                phi_z_mp: Callable[[list[F]], mpmath.mpf]) -> list[Finding]:
    """|phi_u(z, Kz)| <= u_bar (and phi_u defined) at points of E(P, level)."""
    Z = _e2e_points(cl, rng)
    ub = _float(cl.u_bar)
    U = phi_z(Z)
    bad = np.flatnonzero(~(np.abs(U) <= ub))
    for k in bad[:3]:
        z = _rational(Z[k])
        if qform(z, cl.P) > cl.level:
            continue
        try:
            with mpmath.workdps(DPS):
                u = phi_z_mp(z)
                if abs(u) > _mp(cl.u_bar) * (1 + MP_MARGIN):
                    return [Finding("claim", f"|phi_u(z, Kz)| = {mpmath.nstr(abs(u), 12)} > u_bar = {float(cl.u_bar)} at z = {[float(v) for v in z]} in E(P, level)")]
        except Undefined as exc:
            return [Finding("claim", f"phi_u is undefined at z = {[float(v) for v in z]} in E(P, level) ({exc})")]
        except Undecidable:
            continue
    return []


def _verified_direct(cl: Claim, reference: dict[str, Any] | None, rng: np.random.Generator) -> list[Finding]:
    out = _gain(cl)
    if any("symmetric" in f.message or "definite" in f.message for f in out):
        return out
    if cl.phi is None:
        return out + [Finding("claim", "a direct certificate without the system definition")]
    if cl.eps != 0:
        out.append(Finding("schema", f"a direct certificate with epsilon {cl.eps}"))
    c = cl.level
    if c < 0:
        return out
    n = cl.n
    Kf = cl.Kf

    def phi_z(Z: np.ndarray) -> np.ndarray:
        return cl.phi_np(np.hstack([Z, (Z @ Kf)[:, None]]))

    def phi_z_mp(z: list[F]) -> mpmath.mpf:
        return cl.phi_mp(list(z) + [sum((k * v for k, v in zip(cl.K, z)), F(0))])

    zero = [F(0)] * n
    try:
        with mpmath.workdps(DPS):
            u0 = phi_z_mp(zero)
            if abs(u0) > _mp(cl.u_bar) * (1 + MP_MARGIN):
                out.append(Finding("claim", f"|phi_u(0, 0)| = {mpmath.nstr(abs(u0), 10)} > u_bar at the origin, which lies in E(P, level)"))
    except Undefined as exc:
        out.append(Finding("claim", f"phi_u is undefined at the origin ({exc})"))
    except Undecidable:
        pass
    cf = _float(c)
    if c == 0 or not (math.isfinite(cf) and cf > 0):
        return out
    ub = _float(cl.u_bar)

    def viol(Z: np.ndarray) -> np.ndarray:
        with np.errstate(all="ignore"):
            return np.abs(phi_z(Z)) - ub

    s, r = search_rays(cl.Pf, cf, viol, _hints_z(cl, reference), rng)
    if s < 1:
        for delta in (1e-12, 1e-10, 1e-8, 1e-6, 1e-4, 1e-2):
            t = s * (1 + delta)
            if t >= 1:
                break
            z = _rational(r * t)
            if qform(z, cl.P) > c:
                continue
            try:
                with mpmath.workdps(DPS):
                    u = phi_z_mp(z)
                    if abs(u) > _mp(cl.u_bar) * (1 + MP_MARGIN):
                        out.append(Finding("claim", f"|phi_u(z, Kz)| = {mpmath.nstr(abs(u), 12)} > u_bar = {float(cl.u_bar)} at z = {[float(v) for v in z]}, z'Pz = {float(qform(z, cl.P)):.9g} <= level {float(c):.9g}"))
                        break
            except Undefined as exc:
                out.append(Finding("claim", f"phi_u is undefined at z = {[float(v) for v in z]} in E(P, level) ({exc})"))
                break
            except Undecidable:
                continue
    out += _end_to_end(cl, rng, phi_z, phi_z_mp)
    out += _level_upper_direct(cl, phi_z_mp)
    return out


def _level_upper_direct(cl: Claim, phi_z_mp: Callable[[list[F]], mpmath.mpf]) -> list[Finding]:
    lu = cl.d.get("level_upper")
    if lu is None:
        return []
    if not isinstance(lu, dict):
        return [Finding("witness", "level_upper: expected an object or null")]
    z = qvec(lu.get("point"), cl.n, "level_upper.point")
    value = qnum(lu.get("value"), "level_upper.value")
    if qform(z, cl.P) > value:
        return [Finding("witness", f"level_upper.point has z'Pz = {float(qform(z, cl.P)):.12g} > level_upper.value {float(value):.12g}")]
    try:
        with mpmath.workdps(DPS):
            u = phi_z_mp(z)
            if abs(u) < _mp(cl.u_bar) * (1 - MP_MARGIN):
                return [Finding("witness", f"level_upper.point does not violate |phi_u| <= u_bar (|phi_u| = {mpmath.nstr(abs(u), 12)})")]
    except (Undefined, Undecidable):
        pass
    return []


def _witnesses_network(cl: Claim) -> list[Finding]:
    out = []
    el = cl.d.get("epsilon_lower")
    if el is not None and cl.phi is not None:
        if not isinstance(el, dict):
            return [Finding("witness", "epsilon_lower: expected an object or null")]
        x = qvec(el.get("point"), len(cl.inputs), "epsilon_lower.point")
        value = qnum(el.get("value"), "epsilon_lower.value")
        if any(not (l <= v <= h) for v, l, h in zip(x, cl.lo, cl.hi)):
            out.append(Finding("witness", "epsilon_lower.point lies outside the workspace"))
        else:
            try:
                with mpmath.workdps(DPS):
                    e = abs(cl.phi_mp(x) / _mp(cl.u_scale) - _mp(cl.net.forward(x)))
                    if e < _mp(value) - MP_MARGIN * (1 + abs(_mp(value))):
                        out.append(Finding("witness", f"epsilon_lower.value {float(value):.17g} is not attained at its point (error {mpmath.nstr(e, 17)})"))
            except Undefined as exc:
                out.append(Finding("claim", f"phi_u undefined at epsilon_lower.point ({exc})"))
            except Undecidable:
                pass
    lu = cl.d.get("level_upper")
    if lu is not None:
        if not isinstance(lu, dict):
            return out + [Finding("witness", "level_upper: expected an object or null")]
        z = qvec(lu.get("point"), cl.n, "level_upper.point")
        value = qnum(lu.get("value"), "level_upper.value")
        if qform(z, cl.P) > value:
            out.append(Finding("witness", f"level_upper.point has z'Pz = {float(qform(z, cl.P)):.12g} > level_upper.value {float(value):.12g}"))
        x = cl.Tz(z)
        on_or_out = any(v >= h or v <= l for v, l, h in zip(x, cl.lo, cl.hi))
        if not on_or_out and abs(cl.net.forward(x)) < cl.beta:
            out.append(Finding("witness", "level_upper.point is inside the workspace and satisfies |N| < u_bar/u_scale - epsilon"))
    return out


def _refuted(cl: Claim) -> list[Finding]:
    cx = cl.d.get("counterexample")
    if not isinstance(cx, dict) or cx.get("kind") not in ("epsilon", "inclusion"):
        return [Finding("witness", "refuted without a readable counterexample")]
    if cl.direct:
        return [Finding("witness", "a refuted direct certificate")]
    if cx["kind"] == "epsilon":
        if cl.phi is None:
            return [Finding("witness", "an epsilon counterexample without the system")]
        x = qvec(cx.get("point"), len(cl.inputs), "counterexample.point")
        if any(not (l <= v <= h) for v, l, h in zip(x, cl.lo, cl.hi)):
            return [Finding("witness", "the epsilon counterexample lies outside the workspace")]
        try:
            with mpmath.workdps(DPS):
                e = abs(cl.phi_mp(x) / _mp(cl.u_scale) - _mp(cl.net.forward(x)))
                if e < _mp(cl.eps) * (1 - MP_MARGIN) - MP_MARGIN:
                    return [Finding("witness", f"the epsilon counterexample has error {mpmath.nstr(e, 12)} <= epsilon {float(cl.eps):.12g}")]
        except Undefined:
            return []  # phi_u undefined on the workspace: the claim was false anyway
        except Undecidable:
            return []
        return []
    z = qvec(cx.get("point"), cl.n, "counterexample.point")
    if qform(z, cl.P) > cl.level:
        return [Finding("witness", f"the inclusion counterexample has z'Pz = {float(qform(z, cl.P)):.12g} > level {float(cl.level):.12g}")]
    x = cl.Tz(z)
    outside = any(v > h or v < l for v, l, h in zip(x, cl.lo, cl.hi))
    if not outside and abs(cl.net.forward(x)) <= cl.beta:
        return [Finding("witness", "the inclusion counterexample is in the workspace and satisfies the tightened constraint")]
    return []


# ------------------------------------------------------------------ the system identity -----------
def _identity(cl: Claim, rng: np.random.Generator) -> list[Finding]:
    """f, g, phi_x, phi_x_inv linearise the dynamics into z' = Az + Bv with u = phi_u(z, v), at
    sample points of E(P, level) (or of the workspace), and phi_u(0, 0) = u_e."""
    s = cl.system
    dyn, maps = s.get("dynamics"), s.get("maps")
    states, flat = s.get("states"), s.get("flat")
    if not isinstance(dyn, dict) or not isinstance(states, list) or not isinstance(flat, list):
        return [Finding("identity", "system: dynamics, states or flat missing")]
    if flat != cl.flat:
        return [Finding("identity", f"system.flat = {flat!r}, expected {cl.flat}")]
    f, g = dyn.get("f"), dyn.get("g")
    px, pxi = maps.get("phi_x"), maps.get("phi_x_inv")
    nx = len(states)
    if not all(isinstance(e, list) for e in (f, g, px, pxi)) or not (len(f) == len(g) == len(px) == nx and len(pxi) == cl.n):
        return [Finding("identity", "system: f, g, phi_x, phi_x_inv have inconsistent lengths")]
    if not all(isinstance(v, str) for v in states) or len(set(states)) != nx or set(states) & set(flat + ["v"]):
        return [Finding("identity", f"system.states = {states!r}: not distinct state names")]
    notes: list[Finding] = []
    try:
        sx = Scope(states, cl.params, cl.defs, notes)
        sz = Scope(flat, cl.params, cl.defs, notes)
        szv = Scope(flat + ["v"], cl.params, cl.defs, notes)
        F_ = [sx.compile(e, f"system.dynamics.f[{i}]") for i, e in enumerate(f)]
        G_ = [sx.compile(e, f"system.dynamics.g[{i}]") for i, e in enumerate(g)]
        X_ = [sz.compile(e, f"system.maps.phi_x[{i}]") for i, e in enumerate(px)]
        Zi = [sx.compile(e, f"system.maps.phi_x_inv[{i}]") for i, e in enumerate(pxi)]
        U_ = szv.compile(maps.get("phi_u"), "system.maps.phi_u")
        ue = s.get("u_e")
        UE = szv.compile(ue, "system.u_e") if isinstance(ue, str) else ("num", qnum(ue, "system.u_e")) if ue is not None else None
    except Malformed as exc:
        return [Finding("identity", f"system does not parse: {exc}")]
    except Undecidable:
        return []
    pts = _identity_points(cl, rng)
    out: list[Finding] = []
    with mpmath.workdps(DPS):
        tol = mpmath.mpf(10) ** -20
        if UE is not None:
            try:
                u0 = ev_mp(U_, {**{z: mpmath.mpf(0) for z in flat}, "v": mpmath.mpf(0)})
                ue0 = ev_mp(UE, {**{z: mpmath.mpf(0) for z in flat}, "v": mpmath.mpf(0)})
                if abs(u0 - ue0) > tol * (1 + abs(u0)):
                    out.append(Finding("identity", f"phi_u(0, 0) = {mpmath.nstr(u0, 12)} but u_e = {mpmath.nstr(ue0, 12)}"))
            except (Undefined, Undecidable):
                pass
        for z, v in pts:
            zenv = {name: _mp(val) for name, val in zip(flat, z)}
            try:
                x = [ev_mp(e, zenv) for e in X_]
                xenv = dict(zip(states, x))
                back = [ev_mp(e, xenv) for e in Zi]
                for i, (a, b) in enumerate(zip(back, zenv.values())):
                    if abs(a - b) > tol * (1 + abs(b)):
                        out.append(Finding("identity", f"phi_x_inv(phi_x(z))[{i}] = {mpmath.nstr(a, 12)} != z{i + 1} = {mpmath.nstr(b, 12)} at z = {[float(t) for t in z]}"))
                        return out
                u = ev_mp(U_, {**zenv, "v": _mp(v)})
                xdot = [ev_mp(fe, xenv) + ev_mp(ge, xenv) * u for fe, ge in zip(F_, G_)]
                for i, e in enumerate(Zi):
                    def along(h: Any, e: Any = e) -> Any:
                        return ev_mp(e, {nm: xi + h * di for nm, xi, di in zip(states, x, xdot)})
                    zdot = mpmath.diff(along, 0)
                    want = sum((_mp(cl.A[i][j]) * zenv[flat[j]] for j in range(cl.n)), mpmath.mpf(0)) + _mp(cl.B[i][0]) * _mp(v)
                    if abs(zdot - want) > mpmath.mpf(10) ** -15 * (1 + abs(want) + sum(abs(t) for t in xdot)):
                        out.append(Finding("identity", f"d/dt phi_x_inv(x)[{i}] = {mpmath.nstr(zdot, 12)} but (Az + Bv)[{i}] = {mpmath.nstr(want, 12)} at z = {[float(t) for t in z]}, v = {float(v)}"))
                        return out
            except Undefined as exc:
                out.append(Finding("identity", f"a map is undefined at z = {[float(t) for t in z]}, v = {float(v)} ({exc})"))
                return out
            except (Undecidable, ZeroDivisionError, OverflowError, ValueError):
                continue
    return out


def _identity_points(cl: Claim, rng: np.random.Generator) -> list[tuple[list[F], F]]:
    n = cl.n
    Z = None
    c = _float(cl.level)
    pd = all(cl.P[i][j] == cl.P[j][i] for i in range(n) for j in range(n)) and positive_definite(cl.P)
    if pd and math.isfinite(c) and c > 0:
        U = _unit_p(rng.normal(size=(4, n)), cl.Pf) * math.sqrt(c)
        Z = np.vstack([U * 0.99, U * 0.4])
    if Z is None or len(Z) == 0:
        Z = rng.uniform(-0.1, 0.1, size=(6, n))
    pts = []
    for k, z in enumerate(Z):
        zq = _rational(z)
        kz = sum((a * b for a, b in zip(cl.K, zq)), F(0))
        v = kz if k % 2 == 0 else kz + F(float(rng.uniform(-0.5, 0.5)))
        pts.append((zq, v))
    return pts


# ------------------------------------------------------------------ duplicates and schema ---------
def _duplicates(data: dict[str, Any]) -> list[Finding]:
    """Values written twice outside ``summary`` (informational restatements such as format 1's
    ``system.phi_u_expanded`` or ``network.config``, which the kernel declares informational, are
    not compared)."""
    s = data.get("system")
    if not isinstance(s, dict):
        return []
    out = []

    def same_num(a: Any, b: Any) -> bool | None:
        try:
            return qnum(a, "") == qnum(b, "")
        except (Malformed, Undecidable):
            return None

    for key in ("u_bar", "u_scale"):
        if key in s or key in data:
            ok = same_num(data.get(key), s.get(key))
            if ok is False or (ok is None and data.get(key) != s.get(key)):
                out.append(Finding("duplicate", f"{key} = {data.get(key)!r} but system.{key} = {s.get(key)!r}"))
    if "model" in data and data.get("model") != s.get("name"):
        out.append(Finding("duplicate", f"model = {data.get('model')!r} but system.name = {s.get('name')!r}"))
    net, ws = data.get("network"), data.get("workspace")
    if isinstance(net, dict) and "network_inputs" in s and net.get("inputs") != s.get("network_inputs"):
        out.append(Finding("duplicate", f"network.inputs = {net.get('inputs')!r} but system.network_inputs = {s.get('network_inputs')!r}"))
    sw = s.get("workspace")
    if isinstance(net, dict) and isinstance(ws, dict) and isinstance(net.get("inputs"), list):
        if not isinstance(sw, dict):
            out.append(Finding("duplicate", "system.workspace missing while the certificate has a workspace"))
        else:
            names = net["inputs"]
            if set(map(str, names)) != set(sw):
                out.append(Finding("duplicate", f"system.workspace names {sorted(sw)} differ from network.inputs {names}"))
            for i, name in enumerate(names):
                pair = sw.get(name) if isinstance(name, str) else None
                lo = ws.get("lower")[i] if isinstance(ws.get("lower"), list) and i < len(ws["lower"]) else None
                hi = ws.get("upper")[i] if isinstance(ws.get("upper"), list) and i < len(ws["upper"]) else None
                if not (isinstance(pair, list) and len(pair) == 2 and same_num(pair[0], lo) and same_num(pair[1], hi)):
                    out.append(Finding("duplicate", f"workspace of {name!r} = [{lo!r}, {hi!r}] but system.workspace.{name} = {pair!r}"))
    return out


#: Top-level keys every certificate carries (contracts section 3) plus the format and the proof.
REQUIRED = ("model", "system", "network", "workspace", "u_bar", "u_scale", "epsilon", "epsilon_lower", "A", "B",
            "K", "P", "kappa", "level", "level_upper", "status", "format", "proof")
#: Objects whose keys are names chosen by the model, not schema keys.
_MAPS = (("system", "parameters"), ("system", "definitions"), ("system", "workspace"))


#: Format 1's descriptive fields, declared informational (their contents are never read): opaque.
_OPAQUE = frozenset({"summary", "gain", "tools", "system.description", "system.config", "system.network",
                     "system.phi_u_expanded", "network.input_lower", "network.input_upper", "network.model",
                     "network.config", "counterexample.violation", "reason"})


def key_paths(data: Any, path: tuple[str, ...] = ()) -> set[str]:
    """Normalised key paths (list indices as ``[]``, model-chosen names as ``*``); the contents of
    ``summary`` and of format 1's informational fields are not descended into."""
    out: set[str] = set()
    if isinstance(data, dict):
        for k, v in data.items():
            kk = "*" if path in _MAPS else str(k)
            p = path + (kk,)
            out.add(".".join(p))
            if ".".join(p) not in _OPAQUE:
                out |= key_paths(v, p)
    elif isinstance(data, list):
        for v in data:
            out |= key_paths(v, path + ("[]",))
    return out


def _schema(data: dict[str, Any], known: set[str] | None) -> list[Finding]:
    out = [Finding("schema", f"{k}: required key missing") for k in REQUIRED if k not in data]
    if data.get("system") is None and data.get("model") is not None:
        out.append(Finding("schema", "system: required for a model certificate"))
    if known is not None:
        for p in sorted(key_paths(data) - known):
            out.append(Finding("schema", f"{p}: unknown key outside summary"))
    return out
