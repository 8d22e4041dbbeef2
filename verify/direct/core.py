r"""The direct baseline (no network): certify :math:`E(P, c) \subseteq \{z : |\phi_u(z, Kz)| \le \bar u\}` on phi_u.

This is what the pipeline would certify if it used the exact constraint instead of the network's
tightened one; it bounds from above what any network-based level can reach.

Rigorous branch and bound
-------------------------
Boxes in z (all n flat coordinates: ``v = Kz`` involves every one) are bisected at their midpoints
along one coordinate per split, from a root box :math:`R \supseteq E(P, c)`
(:math:`|z_i| \le r_i`, :math:`r_i \ge \sqrt{c\,(P^{-1})_{ii}}`, checked exactly; each :math:`r_i` a
dyadic with an 8-bit mantissa, so that every midpoint down to depth :data:`MAX_DEPTH` per coordinate
is an exact double). A box :math:`B` is closed as

``outside``
    when it does not meet the ellipsoid: for any :math:`z_0`, convexity gives
    :math:`z'Pz \ge 2 z_0' P z - z_0' P z_0` (the tangent plane), whose minimum over :math:`B` is
    attained at a vertex; with :math:`z_0` the (floating-point) minimiser of :math:`z'Pz` over
    :math:`B` this bound is tight, and it is evaluated in ``arb`` with the exact rational :math:`P`
    (outward rounding). The box is outside when the bound exceeds :math:`c`.
``inside``
    when the enclosure of :math:`\phi_u(z, Kz)` over :math:`B` lies in :math:`[-\bar u, \bar u]`
    (exact :math:`\bar u`). The enclosure is the intersection of the natural interval extension
    (:func:`verify.model.eval_interval` on the model's expression; ``v`` enclosed as :math:`K B`) and
    the mean-value form :math:`\phi_u(m, Km) + \sum_i D_i(B)\,[-h_i, h_i]` with
    :math:`D_i = \partial_{z_i}\phi_u + K_i\,\partial_v \phi_u` enclosed over :math:`B` from the
    symbolic derivatives. Both raise on a possible domain violation (phi_u must be defined on the
    whole box): such a box cannot be closed as inside and is split.

A box that is neither is probed at its midpoint and at :math:`z_0`: a point with
:math:`z'Pz \le c` (exact rationals) whose rigorous enclosure of :math:`\phi_u` lies outside
:math:`[-\bar u, \bar u]` (or at which phi_u is certainly undefined) refutes the level.

The tree is the pre-order bisection format of ``proof.epsilon_tree`` in
:mod:`verify.check.kernel` (an int = split dimension at the midpoint, -1 = leaf), with one kind
(``'outside'``/``'inside'``) per leaf in pre-order; :func:`check_direct_tree` replays it.

The largest level
-----------------
:func:`direct_level` first casts rays (:func:`ray_cast_limit`): for directions on the P-sphere, the
first :math:`t` where :math:`|\phi_u(t d, K t d)| = \bar u`; the minimum of :math:`t^2` is an
*upper* estimate of the exact limit, and the ray point pushed slightly outward, re-evaluated
rigorously at high precision, refutes every level above its :math:`z'Pz`. Then

``best_first`` (default)
    one branch and bound over the root box of the refuted level, with open boxes ordered by their
    rigorous lower bound :math:`L(B)` of :math:`z'Pz`. Every box with :math:`L(B) \le c` is resolved
    (inside, or split), so at any time every level below the smallest open :math:`L(B)` is proven,
    with the tree of the current leaves (open ones are ``outside`` for such a level). Probed
    counterexamples lower the refuted level. It stops when the relative gap between the two is at
    most ``rel_tol``.
``bisection``
    bisection on the level, one fixed-level branch and bound (:func:`certify_direct`) per step.

Both return a proven lower level (with its tree) and a refuted upper level (with the counterexample).
"""

from __future__ import annotations

import heapq
import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from decimal import Decimal
from fractions import Fraction
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.linalg
import scipy.optimize
from flint import arb, ctx, fmpq

from verify.errors import DimensionError, IllPosedError, InputError, SolverError, Verdict
from verify.model import ExprDomainError, Interval, diff, eval_interval, eval_numpy
from verify.model import interval as iv
from verify.model.spec import FLAT_INPUT

if TYPE_CHECKING:  # pragma: no cover
    from verify.gains.core import Gain
    from verify.model import FlatModel

logger = logging.getLogger(__name__)

#: Leaf kinds of a direct tree.
LEAF_KINDS = ("outside", "inside")
#: Bisection depth cap per coordinate. With 8-bit root mantissas every midpoint is then an exact
#: double (8 + MAX_DEPTH <= 53 bits). A box that would need a deeper split is not closed
#: (inconclusive); larger allows finer boxes.
MAX_DEPTH = 44
#: Mantissa bits of the root half-widths (rounded up). More bits fit the ellipsoid tighter and
#: leave fewer bits for depth.
ROOT_MANTISSA_BITS = 8
#: Default box budget of one branch and bound. Running out is inconclusive (fixed level) or leaves
#: a larger gap (best first): never unsound.
DIRECT_MAX_BOXES = 400_000
#: Random points just inside the boundary of E(P, c) tried as counterexamples before a fixed-level
#: branch and bound (a too-large level is violated in a thin sliver at the boundary).
BOUNDARY_PROBES = 4096
#: Working precision (bits) of the high-precision re-evaluation of a counterexample.
HIGH_PRECISION = 200
#: Outward push factors tried on a ray-cast boundary point until it is a proven counterexample.
RAY_PUSH = (1e-12, 1e-11, 1e-10, 1e-9, 1e-8, 1e-7, 1e-6, 1e-5)
#: Default number of ray directions and the ray length scanned (in units of the P-norm, so levels
#: up to RAY_T_MAX**2), with the scan's grid points. A violation thinner than the grid step can be
#: missed, which only makes the estimate larger (it stays an upper estimate).
RAY_DIRECTIONS = 4096
RAY_T_MAX = 10.0
RAY_GRID = 400


#: A point in z: a sequence of doubles or a 1-d array.
Point = Sequence[float] | np.ndarray


def _readonly(a: Any) -> np.ndarray:
    out = np.array(a, dtype=float, copy=True)
    out.setflags(write=False)
    return out


def _exact_str(x: float | Fraction) -> str:
    """The exact value of a double (its finite decimal expansion) or a Fraction as ``p/q``."""
    if isinstance(x, Fraction):
        return str(x.numerator) if x.denominator == 1 else f"{x.numerator}/{x.denominator}"
    return format(Decimal(x), "f") if x != int(x) else str(int(x))


def _float_up(q: Fraction) -> float:
    """The smallest double >= q."""
    f = float(q)
    return f if Fraction(f) >= q else math.nextafter(f, math.inf)


def _float_down(q: Fraction) -> float:
    """The largest double <= q."""
    f = float(q)
    return f if Fraction(f) <= q else math.nextafter(f, -math.inf)


# ================================================================================================
# Results
# ================================================================================================
@dataclass(frozen=True)
class RayCastResult:
    """Ray-casting estimate of the exact-constraint limit (an upper estimate).

    Attributes
    ----------
    limit
        min over directions of t^2, t the first crossing of |phi_u(t d, K t d)| = u_bar along the
        direction d (d'Pd = 1); an upper estimate of the largest admissible level.
    point
        The crossing point t d of the best direction, on the violating side (in floats).
    directions
        Number of directions sampled.
    crossings
        How many of them cross within the scanned length.
    refined
        Whether the best direction was refined by a local minimisation over the sphere.
    sampled_limit
        The minimum over the sampled directions alone (before refinement).
    seed, seconds
        Sampler seed; wall-clock time.
    """

    limit: float
    point: np.ndarray
    directions: int
    crossings: int
    refined: bool
    sampled_limit: float
    seed: int
    seconds: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "point", _readonly(self.point))

    def to_dict(self) -> dict[str, Any]:
        return {"limit": self.limit, "point": self.point.tolist(), "directions": self.directions,
                "crossings": self.crossings, "refined": self.refined, "sampled_limit": self.sampled_limit,
                "seed": self.seed, "seconds": self.seconds}


@dataclass(frozen=True)
class Counterexample:
    """A point z with z'Pz <= level exactly and |phi_u(z, Kz)| > u_bar (or phi_u undefined at z),
    re-evaluated at :data:`HIGH_PRECISION` bits.

    Attributes
    ----------
    z
        The point (doubles, exact).
    q
        z'Pz rounded up to a double (exact rational value <= q).
    u_lower, u_upper
        Outward-rounded bounds of phi_u(z, Kz) (NaN when undefined).
    kind
        ``'violation'`` or ``'undefined'``.
    """

    z: np.ndarray
    q: float
    u_lower: float
    u_upper: float
    kind: str

    def __post_init__(self) -> None:
        object.__setattr__(self, "z", _readonly(self.z))

    def to_dict(self) -> dict[str, Any]:
        return {"z": [_exact_str(float(x)) for x in self.z], "q": self.q, "u_lower": self.u_lower,
                "u_upper": self.u_upper, "kind": self.kind}


@dataclass(frozen=True)
class DirectCheck:
    """Outcome of the fixed-level branch and bound (:func:`certify_direct`).

    Attributes
    ----------
    level
        The level c asked for.
    verdict
        VERIFIED (tree closed), REFUTED (counterexample) or INCONCLUSIVE (budget or depth cap).
    boxes
        Boxes examined.
    tree, leaf_kinds
        Pre-order bisection tree and leaf kinds over ``root_lower``/``root_upper`` (VERIFIED only;
        empty otherwise).
    root_lower, root_upper
        The root box (dyadic doubles).
    counterexample
        The refuting point (REFUTED only).
    reason
        One line on how it ended.
    seconds
        Wall-clock time.
    """

    level: float
    verdict: Verdict
    boxes: int
    tree: tuple[int, ...]
    leaf_kinds: tuple[str, ...]
    root_lower: np.ndarray
    root_upper: np.ndarray
    counterexample: Counterexample | None
    reason: str
    seconds: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "root_lower", _readonly(self.root_lower))
        object.__setattr__(self, "root_upper", _readonly(self.root_upper))
        object.__setattr__(self, "tree", tuple(int(t) for t in self.tree))
        object.__setattr__(self, "leaf_kinds", tuple(self.leaf_kinds))

    @property
    def certified(self) -> bool:
        return self.verdict is Verdict.VERIFIED

    def to_dict(self) -> dict[str, Any]:
        return {
            "level": _exact_str(self.level), "verdict": self.verdict.value, "boxes": self.boxes,
            "root": {"lower": [_exact_str(float(x)) for x in self.root_lower],
                     "upper": [_exact_str(float(x)) for x in self.root_upper]},
            "tree": list(self.tree), "leaf_kinds": list(self.leaf_kinds),
            "counterexample": None if self.counterexample is None else self.counterexample.to_dict(),
            "reason": self.reason, "seconds": self.seconds,
        }


@dataclass(frozen=True)
class DirectResult:
    """The largest level certified directly on phi_u, and a refuted level above it.

    Attributes
    ----------
    model, gain
        Names.
    certified_level
        Proven: E(P, certified_level) lies in {z : |phi_u(z, Kz)| <= u_bar} (phi_u defined on it),
        by the tree below; 0.0 (and an empty tree) when nothing was certified within the budget.
    refuted_level
        Proven: ``counterexample`` lies in E(P, refuted_level) and violates the constraint.
    counterexample
        The refuting point, re-evaluated at high precision.
    ray_cast
        The ray-casting estimate used to start.
    rel_gap
        (refuted_level - certified_level) / refuted_level.
    converged
        rel_gap <= rel_tol.
    method
        ``'best_first'`` or ``'bisection'``.
    boxes
        Boxes examined in total.
    tree, leaf_kinds, root_lower, root_upper
        The proof of ``certified_level`` (pre-order bisection tree, see the module docstring).
    rel_tol, seconds
        The tolerance asked for; wall-clock time (ray casting included unless ``ray`` was given).
    """

    model: str
    gain: str
    certified_level: float
    refuted_level: float
    counterexample: Counterexample
    ray_cast: RayCastResult
    rel_gap: float
    converged: bool
    method: str
    boxes: int
    tree: tuple[int, ...] = field(repr=False)
    leaf_kinds: tuple[str, ...] = field(repr=False)
    root_lower: np.ndarray = field(repr=False)
    root_upper: np.ndarray = field(repr=False)
    rel_tol: float = 1e-3
    seconds: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "root_lower", _readonly(self.root_lower))
        object.__setattr__(self, "root_upper", _readonly(self.root_upper))
        object.__setattr__(self, "tree", tuple(int(t) for t in self.tree))
        object.__setattr__(self, "leaf_kinds", tuple(self.leaf_kinds))

    @property
    def ratio(self) -> float:
        """certified_level / ray-cast limit."""
        return self.certified_level / self.ray_cast.limit

    @property
    def leaves(self) -> int:
        return len(self.leaf_kinds)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict; the levels, the root box and the counterexample as exact decimals."""
        return {
            "model": self.model, "gain": self.gain,
            "certified_level": _exact_str(self.certified_level),
            "refuted_level": _exact_str(self.refuted_level),
            "counterexample": self.counterexample.to_dict(),
            "ray_cast": self.ray_cast.to_dict(),
            "rel_gap": self.rel_gap, "converged": self.converged, "method": self.method,
            "boxes": self.boxes, "leaves": self.leaves,
            "root": {"lower": [_exact_str(float(x)) for x in self.root_lower],
                     "upper": [_exact_str(float(x)) for x in self.root_upper]},
            "tree": list(self.tree), "leaf_kinds": list(self.leaf_kinds),
            "rel_tol": self.rel_tol, "seconds": self.seconds,
        }


# ================================================================================================
# The rigorous primitives
# ================================================================================================
class _Direct:
    """phi_u(z, Kz) and z'Pz for one model and gain: float, interval and exact evaluations."""

    def __init__(self, model: FlatModel, gain: Gain) -> None:
        n = model.n
        P = np.asarray(gain.P, dtype=float)
        K = np.asarray(gain.K, dtype=float)
        if P.shape != (n, n) or K.shape != (n,):
            raise DimensionError(f"gain: expected P {n}x{n} and K of length {n} for model {model.name}, found "
                                 f"{'x'.join(map(str, P.shape))} and {'x'.join(map(str, K.shape))}")
        self.model = model
        self.n = n
        self.P, self.K = P, K
        self.P_q = [[Fraction(x) for x in row] for row in gain.P_exact]
        self.K_q = [Fraction(x) for x in gain.K_exact]
        if any(self.P_q[i][j] != self.P_q[j][i] for i in range(n) for j in range(n)):
            raise IllPosedError(f"gain '{gain.name}': P is not symmetric")
        self.Pinv_diag = _exact_inverse_diagonal(self.P_q, f"gain '{gain.name}': P")
        self.u_bar_q = Fraction(model.u_bar_exact)
        self.u_bar = float(model.u_bar_exact)
        self.flat = model.flat_names
        self.inputs = model.network_inputs
        self.expr = model.phi_u_expr
        self.grad_exprs = tuple(diff(self.expr, name) for name in self.inputs)
        # network input j as a row of T (v = K z): ("z", i) or ("v", None)
        self.input_rows: list[tuple[str, int]] = []
        for name in self.inputs:
            if name == FLAT_INPUT:
                self.input_rows.append(("v", -1))
            else:
                self.input_rows.append(("z", self.flat.index(name)))
        self._P_arb = [[arb(fmpq(x.numerator, x.denominator)) for x in row] for row in self.P_q]
        self._prec = ctx.prec
        self._K_iv = [Interval.point(k) for k in self.K_q]
        self._ubar_iv = Interval.point(self.u_bar_q)
        self._L = np.linalg.cholesky(P)

    # -- floats ----------------------------------------------------------------------------------
    def phi_float(self, Z: np.ndarray) -> np.ndarray:
        """phi_u(z, Kz) in doubles for rows Z (N x n); NaN where undefined."""
        env: dict[str, Any] = {name: Z[:, k] for k, name in enumerate(self.flat)}
        env[FLAT_INPUT] = Z @ self.K
        out = eval_numpy(self.expr, env, check=False)
        return np.broadcast_to(np.asarray(out, dtype=float), (Z.shape[0],)).copy()

    def violated_float(self, Z: np.ndarray) -> np.ndarray:
        """Floating-point predicate |phi_u(z, Kz)| > u_bar or undefined, rows Z (N x n)."""
        with np.errstate(all="ignore"):
            return ~(np.abs(self.phi_float(Z)) <= self.u_bar)

    # -- exact / rigorous --------------------------------------------------------------------------
    def q_exact(self, z: Point) -> Fraction:
        zq = [Fraction(float(x)) for x in z]
        return sum((zq[i] * self.P_q[i][j] * zq[j] for i in range(self.n) for j in range(self.n)), Fraction(0))

    def _env(self, z_iv: list[Interval], K_iv: list[Interval] | None = None) -> dict[str, Interval]:
        Kv = self._K_iv if K_iv is None else K_iv
        env: dict[str, Interval] = {}
        for name, (kind, i) in zip(self.inputs, self.input_rows):
            if kind == "z":
                env[name] = z_iv[i]
            else:
                acc = iv.mul(Kv[0], z_iv[0])
                for k in range(1, self.n):
                    acc = iv.add(acc, iv.mul(Kv[k], z_iv[k]))
                env[name] = acc
        return env

    def point_enclosure(self, z: Point) -> tuple[Interval | None, bool]:
        """Rigorous enclosure of phi_u(z, Kz) at a point (doubles exact). Returns (enclosure, certainly
        undefined); the enclosure is None when phi_u may be undefined there."""
        zi = [Interval(arb(float(x)), arb(float(x))) for x in z]
        K_iv = None if ctx.prec == self._prec else [Interval.point(k) for k in self.K_q]
        try:
            return eval_interval(self.expr, self._env(zi, K_iv)), False
        except ExprDomainError as exc:
            return None, bool(exc.certain)

    def point_violates(self, z: Point) -> bool:
        """Rigorous: phi_u(z, Kz) certainly outside [-u_bar, u_bar] or certainly undefined."""
        enc, undefined = self.point_enclosure(z)
        if enc is None:
            return undefined
        return self._outside(enc)

    def _outside(self, enc: Interval) -> bool:
        return bool(enc.lo > self._ubar_iv.hi or enc.hi < -self._ubar_iv.hi)

    def _inside(self, enc: Interval) -> bool:
        return bool(enc.lo >= -self._ubar_iv.lo and enc.hi <= self._ubar_iv.lo)

    def box_enclosure(self, lo: np.ndarray, hi: np.ndarray) -> tuple[Interval | None, Interval | None, np.ndarray | None]:
        """Rigorous enclosure of phi_u(z, Kz) over the box (natural extension intersected with the
        mean-value form). Returns (enclosure or None when possibly undefined, midpoint enclosure or
        None, magnitudes of the enclosed partial derivatives D_i or None)."""
        zi = [Interval(arb(float(a)), arb(float(b))) for a, b in zip(lo, hi)]
        env = self._env(zi)
        try:
            nat: Interval | None = eval_interval(self.expr, env)
        except ExprDomainError:
            nat = None
        if nat is not None and self._inside(nat):
            return nat, None, None
        mid = 0.5 * (lo + hi)  # exact: dyadic endpoints (see MAX_DEPTH)
        pm, _ = self.point_enclosure(mid)
        try:
            G = [eval_interval(e, env) for e in self.grad_exprs]
        except ExprDomainError:
            return nat, pm, None
        D: list[Interval] = []
        for i in range(self.n):
            acc = Interval(arb(0), arb(0))
            for g, (kind, j) in zip(G, self.input_rows):
                if kind == "z" and j == i:
                    acc = iv.add(acc, g)
                elif kind == "v":
                    acc = iv.add(acc, iv.mul(g, self._K_iv[i]))
            D.append(acc)
        mags = np.array([float(max(abs(d.lo), abs(d.hi))) for d in D])
        if pm is None or nat is None:
            return nat, pm, mags
        enc = pm
        for i in range(self.n):
            h = float(0.5 * (hi[i] - lo[i]))  # exact
            enc = iv.add(enc, iv.mul(D[i], Interval(arb(-h), arb(h))))
        lo_e = max(nat.lo, enc.lo)
        hi_e = min(nat.hi, enc.hi)
        return Interval(lo_e, hi_e), pm, mags

    def qmin(self, lo: np.ndarray, hi: np.ndarray) -> tuple[arb, np.ndarray]:
        """A rigorous lower bound of min z'Pz over the box (an exact ``arb`` point) and the float
        minimiser estimate z0 used for the tangent-plane bound."""
        z0 = _box_qp(self.P, lo, hi)
        n = self.n
        Pa = self._P_arb
        za = [arb(float(x)) for x in z0]
        total = arb(0)
        q0 = arb(0)
        for i in range(n):
            gi = arb(0)
            for j in range(n):
                gi += Pa[i][j] * za[j]
            q0 += za[i] * gi
            gi = 2 * gi
            a = (gi * arb(float(lo[i]))).lower()
            b = (gi * arb(float(hi[i]))).lower()
            total += min(b, a)
        bound = (total - q0).lower()
        if bound < 0:
            bound = arb(0)
        return bound, z0

    def counterexample(self, z: np.ndarray) -> Counterexample | None:
        """Re-evaluate a candidate at high precision; a :class:`Counterexample` if it violates."""
        with ctx.workprec(HIGH_PRECISION):
            enc, undefined = self.point_enclosure(z)
            if enc is None:
                if not undefined:
                    return None
                kind, lo_u, hi_u = "undefined", math.nan, math.nan
            else:
                ub = Interval.point(self.u_bar_q)
                if not (enc.lo > ub.hi or enc.hi < -ub.hi):
                    return None
                kind = "violation"
                lo_u, hi_u = enc.bounds()
        return Counterexample(z=np.array(z, dtype=float), q=_float_up(self.q_exact(z)), u_lower=lo_u,
                              u_upper=hi_u, kind=kind)

    # -- root box ------------------------------------------------------------------------------------
    def root_box(self, level: float) -> tuple[np.ndarray, np.ndarray]:
        """Symmetric dyadic box |z_i| <= r_i containing E(P, level), checked exactly."""
        c = Fraction(level)
        r = np.empty(self.n)
        for i in range(self.n):
            need = c * self.Pinv_diag[i]  # r_i^2 must be >= this
            x = math.sqrt(float(need)) * (1 + 1e-12) + 1e-300
            e = math.frexp(x)[1] - ROOT_MANTISSA_BITS
            m = math.ceil(x / 2.0**e)
            ri = math.ldexp(m, e)
            while Fraction(ri) ** 2 < need:
                m += 1
                ri = math.ldexp(m, e)
            r[i] = ri
        return -r, r.copy()

    def root_contains(self, lower: np.ndarray, upper: np.ndarray, level: float) -> bool:
        """Exact check that [lower, upper] contains E(P, level)."""
        c = Fraction(level)
        for i in range(self.n):
            need = c * self.Pinv_diag[i]
            lo, hi = Fraction(float(lower[i])), Fraction(float(upper[i]))
            if lo > 0 or hi < 0 or lo * lo < need or hi * hi < need:
                return False
        return True


def _exact_inverse_diagonal(P: list[list[Fraction]], name: str) -> list[Fraction]:
    """Diagonal of P^{-1} by exact Gauss-Jordan elimination; raises if P is singular or not PD."""
    n = len(P)
    M = [row[:] + [Fraction(int(i == j)) for j in range(n)] for i, row in enumerate(P)]
    for c in range(n):
        piv = next((r for r in range(c, n) if M[r][c] != 0), None)
        if piv is None:
            raise IllPosedError(f"{name}: singular")
        M[c], M[piv] = M[piv], M[c]
        p = M[c][c]
        M[c] = [x / p for x in M[c]]
        for r in range(n):
            if r != c and M[r][c] != 0:
                f = M[r][c]
                M[r] = [a - f * b for a, b in zip(M[r], M[c])]
    d = [M[i][n + i] for i in range(n)]
    if any(x <= 0 for x in d):
        raise IllPosedError(f"{name}: not positive definite")
    return d


def _box_qp(P: np.ndarray, lo: np.ndarray, hi: np.ndarray, sweeps: int = 60) -> np.ndarray:
    """Approximate minimiser of z'Pz over a box by cyclic coordinate descent (exact per coordinate).
    Any point gives a valid tangent-plane bound; this one makes it tight."""
    z = np.clip(0.0, lo, hi)
    n = len(z)
    diag = np.diag(P)
    for _ in range(sweeps):
        moved = 0.0
        for i in range(n):
            s = float(P[i] @ z) - diag[i] * z[i]
            new = min(max(-s / diag[i], lo[i]), hi[i])
            moved = max(moved, abs(new - z[i]))
            z[i] = new
        if moved <= 1e-15 * (1.0 + float(np.abs(z).max())):
            break
    return z


def _split_dim(lo: np.ndarray, hi: np.ndarray, root_w: np.ndarray, mags: np.ndarray | None,
               P: np.ndarray, u_bar: float, level: float, depth: np.ndarray) -> int:
    """Split where the box's widths matter most: the enclosure's derivative terms |D_i| w_i (relative
    to u_bar) plus the quadratic form's |dq/dz_i| w_i (relative to the level); the widest side
    relative to the root when no derivative enclosure is available. Coordinates at the depth cap are
    skipped (returns -1 when all are)."""
    w = hi - lo
    if mags is not None and np.all(np.isfinite(mags)):
        m = 0.5 * (lo + hi)
        gq = np.abs(2.0 * (P @ m)) + np.abs(P) @ w
        score = w * (mags / u_bar + gq / max(level, 1e-300))
    else:
        score = w / root_w
    score = np.where(depth < MAX_DEPTH, score, -1.0)
    k = int(np.argmax(score))
    return k if score[k] >= 0 else -1


def _check_level(level: float, what: str = "level") -> float:
    if isinstance(level, bool) or not isinstance(level, (int, float, Fraction)):
        raise InputError(f"{what}: expected a number, found {type(level).__name__}")
    f = float(level)
    if not (math.isfinite(f) and f > 0):
        raise InputError(f"{what}: expected a positive finite number, found {level!r}")
    return f


# ================================================================================================
# Fixed level
# ================================================================================================
def certify_direct(
    model: FlatModel,
    gain: Gain,
    level: float,
    *,
    max_boxes: int = DIRECT_MAX_BOXES,
    probes: int = BOUNDARY_PROBES,
    seed: int = 0,
) -> DirectCheck:
    """Certify or refute E(P, level) ⊆ {z : |phi_u(z, Kz)| <= u_bar} by depth-first branch and bound.

    A quick counterexample search comes first: ``probes`` random points just inside the boundary
    of E(P, level) (where a violation of a slightly too large level lives) are evaluated in floats
    and the violating ones re-evaluated rigorously. Then the branch and bound (module docstring),
    which also probes each box it cannot close at its midpoint, at the closest point to the origin
    and at the midpoint scaled onto the boundary of E(P, level). A box at the depth cap is left
    open and the search goes on (to look for a counterexample elsewhere).

    Parameters
    ----------
    model, gain
        The flat model and the gain (``K``, exact ``P``).
    level
        The level c (a double, taken exactly).
    max_boxes
        Box budget; running out is INCONCLUSIVE.
    probes, seed
        Number of boundary probes (0 for none) and their seed.

    Returns
    -------
    DirectCheck
        VERIFIED with the pre-order tree, REFUTED with a counterexample (re-evaluated at high
        precision), or INCONCLUSIVE.
    """
    c = _check_level(level)
    if not (isinstance(max_boxes, int) and max_boxes >= 1):
        raise InputError(f"max_boxes: expected an integer >= 1, found {max_boxes!r}")
    if not (isinstance(probes, int) and probes >= 0):
        raise InputError(f"probes: expected an integer >= 0, found {probes!r}")
    return _certify(_Direct(model, gain), c, max_boxes, probes=probes, seed=seed)


def _boundary_probe(D: _Direct, c: float, probes: int, seed: int) -> Counterexample | None:
    """A proven counterexample among random points just inside the boundary of E(P, c), if any."""
    if probes <= 0:
        return None
    rng = np.random.default_rng(seed)
    S = rng.normal(size=(probes, D.n))
    S *= (math.sqrt(c) * (1.0 - 2.0**-40)) / np.linalg.norm(S, axis=1)[:, None]
    Z = scipy.linalg.solve_triangular(D._L, S.T, trans="T", lower=True).T
    with np.errstate(all="ignore"):
        u = np.abs(D.phi_float(Z))
    bad = np.flatnonzero(~(u <= D.u_bar))
    order = bad[np.argsort(-np.nan_to_num(u[bad], nan=np.inf))]
    c_q = Fraction(c)
    for k in order[:32]:
        if D.q_exact(Z[k]) <= c_q:
            cx = D.counterexample(Z[k])
            if cx is not None:
                return cx
    return None


def _on_boundary(D: _Direct, m: np.ndarray, c: float) -> np.ndarray | None:
    """The point m scaled (towards the origin when outside) onto just inside the boundary of E(P, c)."""
    q = float(m @ D.P @ m)
    if not q > 0:
        return None
    return m * (math.sqrt(c / q) * (1.0 - 2.0**-40))


def _certify(D: _Direct, c: float, max_boxes: int, *, probes: int = 0, seed: int = 0) -> DirectCheck:
    t0 = time.perf_counter()
    rlo, rhi = D.root_box(c)
    root_w = rhi - rlo
    c_arb = arb(c)
    c_q = Fraction(c)
    stack: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = [(rlo, rhi, np.zeros(D.n, dtype=int))]
    tree: list[int] = []
    kinds: list[str] = []
    boxes = 0
    stuck = 0

    def done(verdict: Verdict, reason: str, cx: Counterexample | None = None) -> DirectCheck:
        ok = verdict is Verdict.VERIFIED
        logger.debug("direct level %.10g: %s (%d boxes): %s", c, verdict.value, boxes, reason)
        return DirectCheck(level=c, verdict=verdict, boxes=boxes, tree=tuple(tree) if ok else (),
                           leaf_kinds=tuple(kinds) if ok else (), root_lower=rlo, root_upper=rhi,
                           counterexample=cx, reason=reason, seconds=time.perf_counter() - t0)

    cx0 = _boundary_probe(D, c, probes, seed)
    if cx0 is not None:
        return done(Verdict.REFUTED, f"boundary probe: counterexample at z'Pz = {cx0.q:.10g} <= level", cx0)
    while stack:
        lo, hi, depth = stack.pop()
        if boxes >= max_boxes:
            return done(Verdict.INCONCLUSIVE, f"box budget of {max_boxes} exhausted")
        boxes += 1
        L, z0 = D.qmin(lo, hi)
        if L > c_arb:
            tree.append(-1)
            kinds.append("outside")
            continue
        enc, pm, mags = D.box_enclosure(lo, hi)
        if enc is not None and D._inside(enc):
            tree.append(-1)
            kinds.append("inside")
            continue
        mid = 0.5 * (lo + hi)
        for p, pre in ((mid, pm), (z0, None), (_on_boundary(D, mid, c), None)):
            if p is None or (pre is not None and not D._outside(pre)):
                continue
            if pre is None and not D.violated_float(p[None, :])[0]:
                continue
            if D.q_exact(p) <= c_q:
                cx = D.counterexample(p)
                if cx is not None:
                    return done(Verdict.REFUTED, f"counterexample at z'Pz = {cx.q:.10g} <= level", cx)
        k = _split_dim(lo, hi, root_w, mags, D.P, D.u_bar, c, depth)
        if k < 0:
            stuck += 1  # left open: the verdict can no longer be VERIFIED; look on for a counterexample
            continue
        tree.append(k)
        m = mid[k]
        d2 = depth.copy()
        d2[k] += 1
        hi_l = hi.copy()
        hi_l[k] = m
        lo_r = lo.copy()
        lo_r[k] = m
        stack.append((lo_r, hi, d2))
        stack.append((lo, hi_l, d2))  # left child next: pre-order
    if stuck:
        return done(Verdict.INCONCLUSIVE, f"{stuck} boxes meet the ellipsoid, cannot be closed and are at the depth cap")
    return done(Verdict.VERIFIED, f"tree closed with {len(kinds)} leaves")


# ================================================================================================
# Replay of a tree
# ================================================================================================
def check_direct_tree(
    model: FlatModel,
    gain: Gain,
    level: float,
    root_lower: Point,
    root_upper: Point,
    tree: Sequence[int],
    leaf_kinds: Sequence[str],
) -> int:
    """Replay a direct tree: the root contains E(P, level) (exact), the tree tiles the root (pre-order,
    complete by construction), and each leaf re-validates as its kind.

    Returns
    -------
    int
        The number of leaves.

    Raises
    ------
    InputError
        A malformed tree, or a leaf (or the root) that does not re-validate (one line naming it).
    """
    c = _check_level(level)
    D = _Direct(model, gain)
    rlo = np.asarray(root_lower, dtype=float)
    rhi = np.asarray(root_upper, dtype=float)
    if rlo.shape != (D.n,) or rhi.shape != (D.n,):
        raise DimensionError(f"root: expected {D.n} lower and upper bounds, found {rlo.shape}, {rhi.shape}")
    if not D.root_contains(rlo, rhi, c):
        raise InputError(f"root: the box does not contain E(P, {c!r})")
    c_arb = arb(c)
    stack = [(rlo, rhi)]
    pos = leaf = 0
    while stack:
        if pos >= len(tree):
            raise InputError("tree: ends before the root box is tiled")
        lo, hi = stack.pop()
        t = tree[pos]
        pos += 1
        if t == -1:
            if leaf >= len(leaf_kinds):
                raise InputError("leaf_kinds: fewer kinds than leaves")
            kind = leaf_kinds[leaf]
            leaf += 1
            if kind == "outside":
                L, _ = D.qmin(lo, hi)
                if not L > c_arb:
                    raise InputError(f"leaf {leaf - 1}: 'outside' box {lo.tolist()}..{hi.tolist()} meets E(P, {c!r})")
            elif kind == "inside":
                enc, _, _ = D.box_enclosure(lo, hi)
                if enc is None or not D._inside(enc):
                    raise InputError(f"leaf {leaf - 1}: 'inside' box {lo.tolist()}..{hi.tolist()}: enclosure {enc!r} "
                                     f"not within +-u_bar")
            else:
                raise InputError(f"leaf_kinds[{leaf - 1}]: expected one of {', '.join(LEAF_KINDS)}, found {kind!r}")
            continue
        if isinstance(t, bool) or not isinstance(t, (int, np.integer)) or not 0 <= int(t) < D.n:
            raise InputError(f"tree[{pos - 1}]: expected -1 or a split dimension in 0..{D.n - 1}, found {t!r}")
        k = int(t)
        m = 0.5 * (lo[k] + hi[k])
        if Fraction(m) * 2 != Fraction(float(lo[k])) + Fraction(float(hi[k])):
            raise InputError(f"tree[{pos - 1}]: the midpoint is not exact in double precision (too deep)")
        hi_l = hi.copy()
        hi_l[k] = m
        lo_r = lo.copy()
        lo_r[k] = m
        stack.append((lo_r, hi))
        stack.append((lo, hi_l))
    if pos != len(tree):
        raise InputError("tree: entries after the root box is tiled")
    if leaf != len(leaf_kinds):
        raise InputError("leaf_kinds: more kinds than leaves")
    return leaf


# ================================================================================================
# Ray casting
# ================================================================================================
def _first_crossing(D: _Direct, dirs: np.ndarray, t_max: float, grid: int) -> np.ndarray:
    """First t in (0, t_max] with a violation along each direction (inf if none), refined by
    bisection between the grid points; returned on the violating side."""
    N, n = dirs.shape
    ts = np.linspace(0.0, t_max, grid + 1)[1:]
    first = np.full(N, np.inf)
    chunk = max(1, 200_000 // grid)
    for s in range(0, N, chunk):
        d = dirs[s:s + chunk]
        bad = D.violated_float((ts[None, :, None] * d[:, None, :]).reshape(-1, n)).reshape(len(d), grid)
        anyb = bad.any(axis=1)
        first[s:s + chunk] = np.where(anyb, ts[np.argmax(bad, axis=1)], np.inf)
    found = np.isfinite(first)
    hi = first[found]
    lo = hi - t_max / grid
    d = dirs[found]
    for _ in range(64):
        mid = 0.5 * (lo + hi)
        bad = D.violated_float(mid[:, None] * d)
        hi = np.where(bad, mid, hi)
        lo = np.where(bad, lo, mid)
        if np.all(hi - lo <= 4 * np.finfo(float).eps * hi):
            break
    out = np.full(N, np.inf)
    out[found] = hi
    return out


def ray_cast_limit(
    model: FlatModel,
    gain: Gain,
    *,
    directions: int = RAY_DIRECTIONS,
    seed: int = 0,
    t_max: float = RAY_T_MAX,
    grid: int = RAY_GRID,
    refine: bool = True,
) -> RayCastResult:
    """Upper estimate of the exact-constraint limit by casting rays on the P-sphere.

    For each direction d (d'Pd = 1, uniform in the Cholesky coordinates), the smallest t with
    |phi_u(t d, K t d)| = u_bar (or phi_u undefined) is found by a grid scan and bisection in floats;
    min t^2 over the directions is an upper estimate of the largest level c with E(P, c) admissible
    (every crossing is a boundary point of the admissible set at level t^2). With ``refine``, the best
    directions are improved by Nelder-Mead over the sphere.

    Parameters
    ----------
    model, gain
        The flat model and the gain.
    directions
        Number of random directions (>= 1).
    seed
        Seed of the direction sampler.
    t_max, grid
        Scanned ray length (P-norm units) and grid points of the scan.
    refine
        Locally minimise the crossing over the direction, from the best sampled directions.

    Raises
    ------
    IllPosedError
        If no direction crosses within ``t_max`` (enlarge it), or the origin itself violates.
    """
    t0 = time.perf_counter()
    if not (isinstance(directions, int) and directions >= 1):
        raise InputError(f"directions: expected an integer >= 1, found {directions!r}")
    if not (math.isfinite(t_max) and t_max > 0):
        raise InputError(f"t_max: expected a positive number, found {t_max!r}")
    if not (isinstance(grid, int) and grid >= 2):
        raise InputError(f"grid: expected an integer >= 2, found {grid!r}")
    D = _Direct(model, gain)
    n = D.n
    if D.violated_float(np.zeros((1, n)))[0]:
        raise IllPosedError("ray casting: the origin itself violates |phi_u(0, 0)| <= u_bar")
    rng = np.random.default_rng(seed)
    S = rng.normal(size=(directions, n))
    S /= np.linalg.norm(S, axis=1)[:, None]

    def to_z(Srows: np.ndarray) -> np.ndarray:
        return scipy.linalg.solve_triangular(D._L, Srows.T, trans="T", lower=True).T

    dirs = to_z(S)
    t = _first_crossing(D, dirs, t_max, grid)
    crossings = int(np.isfinite(t).sum())
    if crossings == 0:
        raise IllPosedError(f"ray casting: no direction crosses |phi_u| = u_bar within t = {t_max} (levels up to "
                            f"{t_max ** 2:g}); enlarge t_max")
    k = int(np.argmin(t))
    best_t, best_s = float(t[k]), S[k]
    sampled = best_t ** 2
    if refine:
        def f(s: np.ndarray) -> float:
            nrm = float(np.linalg.norm(s))
            if nrm == 0:
                return math.inf
            tt = _first_crossing(D, to_z((s / nrm)[None, :]), t_max, grid)[0]
            return float(tt)

        starts = [S[j] for j in np.argsort(t)[: min(3, crossings)]]
        for s0 in starts:
            res = scipy.optimize.minimize(f, s0, method="Nelder-Mead",
                                          options={"xatol": 1e-9, "fatol": 1e-12, "maxiter": 600})
            if math.isfinite(res.fun) and res.fun < best_t:
                best_t, best_s = float(res.fun), res.x / np.linalg.norm(res.x)
    point = best_t * to_z(best_s[None, :])[0]
    limit = float(point @ D.P @ point)
    out = RayCastResult(limit=limit, point=point, directions=directions, crossings=crossings, refined=refine,
                        sampled_limit=sampled, seed=seed, seconds=time.perf_counter() - t0)
    logger.info("ray casting: limit %.10g (sampled %.10g) from %d directions, %.2f s", limit, sampled, directions,
                out.seconds)
    return out


def _refuting_point(D: _Direct, ray: RayCastResult) -> Counterexample:
    """Push the ray point outward until it is a proven counterexample."""
    for eta in RAY_PUSH:
        cx = D.counterexample(ray.point * (1.0 + eta))
        if cx is not None:
            return cx
    raise SolverError("direct: the ray-cast boundary point could not be turned into a proven counterexample")


# ================================================================================================
# The largest level
# ================================================================================================
@dataclass
class _Node:
    lo: np.ndarray
    hi: np.ndarray
    depth: np.ndarray
    L: arb
    z0: np.ndarray
    split: int = -1
    kind: str = "outside"
    children: tuple[int, int] | None = None


def _best_first(D: _Direct, cx: Counterexample, rel_tol: float, max_boxes: int,
                progress: Callable[[float], None] | None) -> tuple[float, Counterexample, int, list[_Node], np.ndarray, np.ndarray]:
    c_ref = cx.q
    rlo, rhi = D.root_box(c_ref)
    root_w = rhi - rlo
    L0, z00 = D.qmin(rlo, rhi)
    nodes = [_Node(rlo, rhi, np.zeros(D.n, dtype=int), L0, z00)]
    heap: list[tuple[float, int]] = [(float(L0), 0)]
    boxes = 0
    stop_reason = "gap"
    while heap:
        if _lower_below(nodes[heap[0][1]].L) >= c_ref * (1.0 - rel_tol):
            break
        if boxes >= max_boxes:
            stop_reason = "budget"
            break
        _, idx = heapq.heappop(heap)
        node = nodes[idx]
        boxes += 1
        lo, hi = node.lo, node.hi
        enc, pm, mags = D.box_enclosure(lo, hi)
        if enc is not None and D._inside(enc):
            node.kind = "inside"
            continue
        mid = 0.5 * (lo + hi)
        for p, pre in ((mid, pm), (node.z0, None)):
            if pre is not None and not D._outside(pre):
                continue
            if pre is None and not D.violated_float(p[None, :])[0]:
                continue
            q = D.q_exact(p)
            if q < Fraction(c_ref):
                c2 = D.counterexample(p)
                if c2 is not None and c2.q < c_ref:
                    cx, c_ref = c2, c2.q
                    logger.debug("direct: counterexample at level %.10g", c_ref)
        k = _split_dim(lo, hi, root_w, mags, D.P, D.u_bar, c_ref, node.depth)
        if k < 0:
            # cannot split: this box caps the certified level at its bound; keep it open
            stop_reason = "depth"
            heapq.heappush(heap, (float(node.L), idx))
            break
        m = mid[k]
        d2 = node.depth.copy()
        d2[k] += 1
        hi_l = hi.copy()
        hi_l[k] = m
        lo_r = lo.copy()
        lo_r[k] = m
        node.split = k
        ids = []
        for clo, chi in ((lo, hi_l), (lo_r, hi)):
            # the child's own bound (not max with the parent's): a replay recomputes exactly this one
            Lc, zc = D.qmin(clo, chi)
            nodes.append(_Node(clo, chi, d2, Lc, zc))
            ids.append(len(nodes) - 1)
            heapq.heappush(heap, (float(Lc), ids[-1]))
        node.children = (ids[0], ids[1])
        if progress is not None and boxes % 1000 == 0:
            progress(min(1.0, float(nodes[heap[0][1]].L) / c_ref))
    # every open leaf has L >= Lmin; certify strictly below it
    Lmin_arb = min((nodes[i].L for _, i in heap), default=arb(c_ref))
    cert = _lower_below(Lmin_arb)
    cert = min(cert, math.nextafter(c_ref, -math.inf))
    logger.debug("direct best-first: stopped on %s after %d boxes", stop_reason, boxes)
    return cert, cx, boxes, nodes, rlo, rhi


def _lower_below(x: arb) -> float:
    """The largest double strictly below every point of the ball ``x`` (0.0 if that is negative)."""
    lo = x.lower()
    f = float(lo)
    while arb(f) >= lo:
        f = math.nextafter(f, -math.inf)
    return max(f, 0.0)


def _serialise(nodes: list[_Node]) -> tuple[list[int], list[str]]:
    tree: list[int] = []
    kinds: list[str] = []
    stack = [0]
    while stack:
        node = nodes[stack.pop()]
        if node.children is None:
            tree.append(-1)
            kinds.append(node.kind)
        else:
            tree.append(node.split)
            stack.append(node.children[1])
            stack.append(node.children[0])
    return tree, kinds


def direct_level(
    model: FlatModel,
    gain: Gain,
    *,
    rel_tol: float = 1e-3,
    method: str = "best_first",
    max_boxes: int = DIRECT_MAX_BOXES,
    directions: int = RAY_DIRECTIONS,
    seed: int = 0,
    ray: RayCastResult | None = None,
    progress: Callable[[float], None] | None = None,
) -> DirectResult:
    """The largest level certified directly on phi_u, with a refuted level within ``rel_tol`` above.

    Parameters
    ----------
    model, gain
        The flat model and the gain.
    rel_tol
        Target relative gap (refuted - certified) / refuted, in (0, 1).
    method
        ``'best_first'`` (one branch and bound ordered by the boxes' bounds of z'Pz) or
        ``'bisection'`` (fixed-level branch and bound per bisection step); see the module docstring.
    max_boxes
        Box budget (of the whole search for ``best_first``, per step for ``bisection``). Running out
        leaves a larger gap (``converged`` False), never an unsound level.
    directions, seed
        Ray casting (:func:`ray_cast_limit`); ignored when ``ray`` is given.
    ray
        A precomputed ray-casting result.
    progress
        Called with a fraction in [0, 1] now and then.

    Returns
    -------
    DirectResult
    """
    t0 = time.perf_counter()
    if not (isinstance(rel_tol, float) and 0 < rel_tol < 1):
        raise InputError(f"rel_tol: expected a float in (0, 1), found {rel_tol!r}")
    if method not in _METHODS:
        raise InputError(f"method: expected one of {', '.join(_METHODS)}, found {method!r}")
    if not (isinstance(max_boxes, int) and max_boxes >= 1):
        raise InputError(f"max_boxes: expected an integer >= 1, found {max_boxes!r}")
    D = _Direct(model, gain)
    if ray is None:
        ray = ray_cast_limit(model, gain, directions=directions, seed=seed)
    cx = _refuting_point(D, ray)
    cert, cx, boxes, tree, kinds, rlo, rhi = _METHODS[method](D, cx, rel_tol, max_boxes, progress)
    if cert <= 0.0:  # nothing certified (budget too small): no tree
        cert, tree, kinds = 0.0, [], []
    gap = (cx.q - cert) / cx.q
    res = DirectResult(model=model.name, gain=gain.name, certified_level=cert, refuted_level=cx.q, counterexample=cx,
                       ray_cast=ray, rel_gap=gap, converged=cert >= cx.q * (1.0 - rel_tol), method=method, boxes=boxes, tree=tuple(tree),
                       leaf_kinds=tuple(kinds), root_lower=rlo, root_upper=rhi, rel_tol=rel_tol,
                       seconds=time.perf_counter() - t0)
    logger.info("direct level (%s): certified %.10g, refuted %.10g, ray cast %.10g, gap %.2e, %d boxes, %.2f s",
                method, cert, cx.q, ray.limit, gap, boxes, res.seconds)
    return res


def _run_best_first(D: _Direct, cx: Counterexample, rel_tol: float, max_boxes: int,
                    progress: Callable[[float], None] | None
                    ) -> tuple[float, Counterexample, int, list[int], list[str], np.ndarray, np.ndarray]:
    cert, cx, boxes, nodes, rlo, rhi = _best_first(D, cx, rel_tol, max_boxes, progress)
    tree, kinds = _serialise(nodes)
    return cert, cx, boxes, tree, kinds, rlo, rhi


def _run_bisection(D: _Direct, cx: Counterexample, rel_tol: float, max_boxes: int,
                   progress: Callable[[float], None] | None
                   ) -> tuple[float, Counterexample, int, list[int], list[str], np.ndarray, np.ndarray]:
    lo, hi = 0.0, cx.q
    best: DirectCheck | None = None
    boxes = 0
    while (hi - lo) > rel_tol * cx.q:
        mid = 0.5 * (lo + hi)
        chk = _certify(D, mid, max_boxes)
        boxes += chk.boxes
        if chk.verdict is Verdict.VERIFIED:
            lo, best = mid, chk
        else:
            hi = mid
            if chk.counterexample is not None and chk.counterexample.q < cx.q:
                cx = chk.counterexample
        if progress is not None:
            progress(min(1.0, rel_tol * cx.q / max(hi - lo, 1e-300)))
    if best is None:
        rlo, rhi = D.root_box(cx.q)
        return 0.0, cx, boxes, [], [], rlo, rhi
    return best.level, cx, boxes, list(best.tree), list(best.leaf_kinds), best.root_lower, best.root_upper


_METHODS: dict[str, Callable[..., tuple[float, Counterexample, int, list[int], list[str], np.ndarray, np.ndarray]]] = {
    "best_first": _run_best_first,
    "bisection": _run_bisection,
}
