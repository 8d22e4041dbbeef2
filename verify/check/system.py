"""The embedded system definition: parsing, consistency with the certificate, and the
linearisation **test** (link ``system``).

The claim in original coordinates (X_K = phi_x(E(P, level)) is invariant for x' = f(x) + g(x) u
under u = phi_u(phi_x^-1(x), K phi_x^-1(x))) needs f, g, phi_x, phi_x_inv to be linearising maps of
the system: phi_x_inv(phi_x(z)) = z and D phi_x_inv(x) (f(x) + g(x) phi_u(z, v)) = A z + B v at
x = phi_x(z). That is an identity between expressions; the kernel does not prove it symbolically.
It *tests* it: at :data:`SAMPLES` deterministic rational points z of E(P, level) (with v = Kz, and
at further points with v drawn from the workspace when v is a network input) it evaluates both
sides in ``arb`` at :data:`SYSTEM_PREC` bits, with the Jacobian of phi_x_inv by forward-mode
differentiation of its expression, and requires every residual ball to contain 0 with a radius
below :data:`RESIDUAL_RADIUS`. It also tests the equilibrium: phi_u(0, 0) = u_e and
f(phi_x(0)) + g(phi_x(0)) u_e = 0. A tampered f, g or map fails unless the change vanishes at every
sample point to within the radius: a test, stated as such in the output and the README.
"""

from __future__ import annotations

import math
import random
from fractions import Fraction as Q
from typing import Any

from flint import arb, ctx

from .expr import DomainFailure, evaluate, parse_expr, value
from .numbers import CheckFailure, exact, num, quad
from .schema import SYSTEM_KEYS, keys, legacy

SAMPLES = 24            #: points of E(P, level) with v = Kz
SAMPLES_FREE_V = 8      #: further points with v drawn from its workspace interval
SYSTEM_PREC = 128       #: arb precision of the test
RESIDUAL_RADIUS = Q(1, 10**20)  #: largest accepted radius of a residual ball (which must contain 0)
SEED = 20261215


def _ident(x: Any, where: str) -> str:
    if not (isinstance(x, str) and x.isidentifier() and x.isascii()):
        raise CheckFailure("structure", f"{where}: expected a name, found {x!r}"[:120])
    return x


def _names(x: Any, n: int | None, where: str) -> list[str]:
    if not isinstance(x, list) or (n is not None and len(x) != n):
        raise CheckFailure("structure", f"{where}: expected a list of {'' if n is None else f'{n} '}names")
    out = [_ident(v, f"{where}[{i}]") for i, v in enumerate(x)]
    if len(set(out)) != len(out):
        raise CheckFailure("structure", f"{where}: names must be distinct")
    return out


def _exprs(x: Any, n: int, where: str) -> list[str]:
    if not isinstance(x, list) or len(x) != n:
        raise CheckFailure("structure", f"{where}: expected a list of {n} expressions")
    for i, e in enumerate(x):
        if not isinstance(e, str):
            raise CheckFailure("structure", f"{where}[{i}]: expected an expression string")
    return list(x)


class System:
    """A certificate's ``system`` object, parsed: the names, the parameters, and the expressions of
    f, g, phi_x, phi_x_inv, phi_u (tuples of :mod:`verify.check.expr`), u_bar, u_scale, u_e."""

    def __init__(self, s: Any, *, n: int, fmt: str, inputs: list[str] | None) -> None:
        S = "system"
        keys(s, S, required=SYSTEM_KEYS, optional=legacy(fmt, "system"))
        self.n = n
        self.name = s["name"]
        if not isinstance(self.name, str) or not self.name:
            raise CheckFailure("structure", "system.name: expected the model's name")
        self.states = _names(s["states"], n, "system.states")
        self.flat = _names(s["flat"], n, "system.flat")
        if self.flat != [f"z{i + 1}" for i in range(n)]:
            raise CheckFailure("structure", f"system.flat: expected z1..z{n}")
        self.input = _ident(s["input"], "system.input")
        taken = set(self.states) | set(self.flat) | {"v", self.input}
        if len(taken) != 2 * n + 2:
            raise CheckFailure("structure", "system: the names of states, flat coordinates, v and the input must be distinct")
        params = s["parameters"]
        if not isinstance(params, dict):
            raise CheckFailure("structure", "system.parameters: expected an object")
        defs = s["definitions"]
        if not isinstance(defs, dict):
            raise CheckFailure("structure", "system.definitions: expected an object")
        for k in list(params) + list(defs):
            _ident(k, f"system.parameters/definitions.{k}")
            if k in taken or k in _FUNC_NAMES:
                raise CheckFailure("structure", f"system: the name {k!r} is taken")
        if set(params) & set(defs):
            raise CheckFailure("structure", "system: a name is both a parameter and a definition")
        self.params = {k: num(v, f"system.parameters.{k}") for k, v in params.items()}
        self.defs = {k: v for k, v in defs.items()}
        for k, v in self.defs.items():
            if not isinstance(v, str):
                raise CheckFailure("structure", f"system.definitions.{k}: expected an expression string")
        dyn = keys(s["dynamics"], "system.dynamics", required={"f", "g"})
        maps = keys(s["maps"], "system.maps", required={"phi_x", "phi_x_inv", "phi_u"})
        self.u_bar = num(s["u_bar"], "system.u_bar")
        self.u_scale = num(s["u_scale"], "system.u_scale")
        self.ws = s["workspace"]
        self.network_inputs = _names(s["network_inputs"], None, "system.network_inputs")
        canonical = self.flat + ["v"]
        if [c for c in canonical if c in self.network_inputs] != self.network_inputs or not self.network_inputs:
            raise CheckFailure("structure", f"system.network_inputs: expected distinct names in the order {canonical}")
        if inputs is not None and inputs != self.network_inputs:
            raise CheckFailure("system", "system.network_inputs differ from network.inputs")

        zs = {k: ("var", k) for k in canonical}
        xs = {k: ("var", k) for k in self.states}
        self.phi_u = self._parse(maps["phi_u"], {k: zs[k] for k in self.network_inputs}, "system.maps.phi_u")
        self.phi_x = [self._parse(e, {k: zs[k] for k in self.flat}, f"system.maps.phi_x[{i}]")
                      for i, e in enumerate(_exprs(maps["phi_x"], n, "system.maps.phi_x"))]
        self.phi_x_inv = [self._parse(e, dict(xs), f"system.maps.phi_x_inv[{i}]")
                          for i, e in enumerate(_exprs(maps["phi_x_inv"], n, "system.maps.phi_x_inv"))]
        self.f = [self._parse(e, dict(xs), f"system.dynamics.f[{i}]") for i, e in enumerate(_exprs(dyn["f"], n, "system.dynamics.f"))]
        self.g = [self._parse(e, dict(xs), f"system.dynamics.g[{i}]") for i, e in enumerate(_exprs(dyn["g"], n, "system.dynamics.g"))]
        u_e = s["u_e"]
        self.u_e = self._parse(u_e if isinstance(u_e, str) else str(num(u_e, "system.u_e")), {}, "system.u_e")

    def _parse(self, src: Any, variables: dict[str, Any], where: str) -> Any:
        names: dict[str, Any] = {k: ("num", v) for k, v in self.params.items()}
        names.update(variables)
        return parse_expr(src, names, where, self.defs)

    def workspace_box(self) -> tuple[list[Q], list[Q]]:
        """``system.workspace`` ({name: [lo, hi]} over the network inputs) as two lists."""
        w = keys(self.ws, "system.workspace", required=set(self.network_inputs))
        lo, hi = [], []
        for k in self.network_inputs:
            pair = w[k]
            if not isinstance(pair, list) or len(pair) != 2:
                raise CheckFailure("structure", f"system.workspace.{k}: expected [lower, upper]")
            lo.append(num(pair[0], f"system.workspace.{k}[0]"))
            hi.append(num(pair[1], f"system.workspace.{k}[1]"))
        return lo, hi

    # -- the linearisation test ---------------------------------------------------------------------
    def test_linearisation(self, *, P: list[list[Q]], K: list[Q], level: Q, v_range: tuple[Q, Q] | None) -> int:
        """Run the test described in the module docstring; returns the number of points tested."""
        saved = ctx.prec
        ctx.prec = SYSTEM_PREC
        try:
            self._test_equilibrium()
            pts = _points_in_ellipsoid(P, level, SAMPLES, K, v_range)
            for z, v in pts:
                self._test_point(z, v)
            return len(pts)
        finally:
            ctx.prec = saved

    def _eval(self, e: Any, env: dict[str, arb], what: str) -> arb:
        try:
            return value(e, env)
        except DomainFailure as exc:
            raise CheckFailure("system", f"{what} is undefined at a sample point ({str(exc).split(': ', 1)[1]})") from None

    def _test_equilibrium(self) -> None:
        z0 = {k: arb(0) for k in self.flat + ["v"]}
        x0 = {s: self._eval(e, z0, f"phi_x[{i}]") for i, (s, e) in enumerate(zip(self.states, self.phi_x))}
        u_e = self._eval(self.u_e, {}, "u_e")
        pu = self._eval(self.phi_u, z0, "phi_u")
        _zero(pu - u_e, "phi_u(0, 0) = u_e")
        for i in range(self.n):
            r = self._eval(self.f[i], x0, f"f[{i}]") + self._eval(self.g[i], x0, f"g[{i}]") * u_e
            _zero(r, f"f(x_e) + g(x_e) u_e = 0 (component {i}, x_e = phi_x(0))")

    def _test_point(self, z: list[Q], v: Q) -> None:
        n = self.n
        zenv = {k: exact(q) for k, q in zip(self.flat, z)}
        zenv["v"] = exact(v)
        where = f"z = {[float(q) for q in z]}, v = {float(v):.6g}"
        x = [self._eval(e, zenv, f"phi_x[{i}]") for i, e in enumerate(self.phi_x)]
        xenv = dict(zip(self.states, x))
        u = self._eval(self.phi_u, zenv, "phi_u")
        fx = [self._eval(e, xenv, f"f[{i}]") for i, e in enumerate(self.f)]
        gx = [self._eval(e, xenv, f"g[{i}]") for i, e in enumerate(self.g)]
        xdot = [a + b * u for a, b in zip(fx, gx)]
        seeded = {s: (xv, tuple(arb(int(i == j)) for j in range(n))) for i, (s, xv) in enumerate(zip(self.states, x))}
        for i, e in enumerate(self.phi_x_inv):
            try:
                zi, grad = evaluate(e, seeded, n)
            except DomainFailure as exc:
                raise CheckFailure("system", f"phi_x_inv[{i}] is undefined at phi_x(z), {where} ({str(exc).split(': ', 1)[1]})") from None
            _zero(zi - exact(z[i]), f"phi_x_inv(phi_x(z)) = z (component {i}) at {where}")
            zdot = sum((gj * xj for gj, xj in zip(grad, xdot)), arb(0))
            target = exact(z[i + 1]) if i + 1 < n else exact(v)
            _zero(zdot - target, f"d/dt phi_x_inv(x) = A z + B v (component {i}) at {where}")


_FUNC_NAMES = {"sin", "cos", "tan", "asin", "acos", "atan", "sqrt", "exp", "log", "sec"}


def _zero(r: arb, what: str) -> None:
    if not (r.contains(0) and r.rad() < exact(RESIDUAL_RADIUS)):
        mid = float(r.mid())
        raise CheckFailure("system", f"the maps do not linearise the dynamics: {what} fails (residual {mid:.3g})")


def _isqrt_q(x: Q, bits: int = 60) -> Q:
    """A rational t >= 0 with t^2 <= x (x >= 0), within 2^-bits relative."""
    if x <= 0:
        return Q(0)
    scale = 1 << (2 * bits)
    return Q(math.isqrt(math.floor(x * scale)), 1 << bits)


def _points_in_ellipsoid(P: list[list[Q]], level: Q, count: int, K: list[Q], v_range: tuple[Q, Q] | None) -> list[tuple[list[Q], Q]]:
    """Deterministic rational points z with z'Pz <= level (directions with coordinates k/16, radii
    drawn in (0, 1]); v = Kz, plus points with v drawn from ``v_range``."""
    rng = random.Random(SEED)
    n = len(P)
    out: list[tuple[list[Q], Q]] = []
    tries = 0
    while len(out) < count + (SAMPLES_FREE_V if v_range else 0) and tries < 10 * count:
        tries += 1
        d = [Q(rng.randint(-16, 16), 16) for _ in range(n)]
        q = quad(d, P)
        if q <= 0:
            continue
        r = Q(rng.randint(1, 16), 16)
        t = _isqrt_q(level * r * r / q)
        z = [t * di for di in d]
        if len(out) < count:
            out.append((z, sum((k * zi for k, zi in zip(K, z)), Q(0))))
        else:
            lo, hi = v_range  # type: ignore[misc]
            out.append((z, lo + (hi - lo) * Q(rng.randint(0, 64), 64)))
    return out
