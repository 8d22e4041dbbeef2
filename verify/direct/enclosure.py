r"""The rigorous primitives of the direct route, for one model and gain (:class:`DirectProblem`).

- :math:`\phi_u(z, Kz)` in doubles (sampling), and rigorously at a point and over a box: the
  natural interval extension intersected with the mean-value form
  :math:`\phi_u(m, Km) + \sum_i D_i(B)\,[-h_i, h_i]`, :math:`D_i = \partial_{z_i}\phi_u +
  K_i\,\partial_v\phi_u` (either raises on a possible domain violation: such a box cannot be
  closed as inside);
- the decision that closes a box as ``inside`` (:meth:`DirectProblem.inside_leaf`): that enclosure
  proposes, the trusted kernel's own rule on the same exact box decides
  (:class:`~verify.direct.leafrule.KernelInsideRule`), so the tree claims only what the kernel accepts;
- a rigorous lower bound of :math:`z'Pz` over a box by the tangent plane at the float minimiser
  :math:`z_0` (:func:`box_qp`): :math:`z'Pz \ge 2 z_0'Pz - z_0'Pz_0`, evaluated in ``arb`` with the
  exact P;
- the dyadic root box :math:`|z_i| \le r_i`, :math:`r_i^2 \ge c\,(P^{-1})_{ii}` (checked exactly);
- the high-precision re-evaluation of a candidate counterexample.
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import TYPE_CHECKING, Any

import numpy as np
from flint import arb, ctx, fmpq

from verify.direct.leafrule import KernelInsideRule
from verify.direct.results import Counterexample, Point
from verify.errors import DimensionError, IllPosedError, InputError
from verify.model import ExprDomainError, Interval, diff, eval_interval, eval_numpy
from verify.model import interval as iv
from verify.model.spec import FLAT_INPUT
from verify.numeric import tolerances as tol
from verify.numeric.linalg import inverse_diagonal
from verify.numeric.rounding import float_up

if TYPE_CHECKING:  # pragma: no cover
    from verify.gains import Gain
    from verify.model import FlatModel

__all__ = ["DirectProblem", "box_qp", "check_level", "lower_below"]


class DirectProblem:
    """phi_u(z, Kz) and z'Pz for one model and gain: float, interval and exact evaluations.

    Parameters
    ----------
    model, gain
        The flat model (its exact phi_u and u_bar) and the gain (``K``, exact ``P``).
    max_depth
        Bisection depth cap per coordinate (read by the searches through this object).
    root_mantissa_bits
        Mantissa bits of the root box's half-widths; ``root_mantissa_bits + max_depth <= 53`` keeps
        every midpoint an exact double.
    high_precision
        Working precision (bits) of the re-evaluation of a counterexample.

    Attributes
    ----------
    n : int
        State dimension.
    P, K : numpy.ndarray
        Float copies of the gain's P and K.
    P_q, K_q : list
        The exact rationals of P and K.
    Pinv_diag : list[Fraction]
        The diagonal of P^{-1}, exactly (root box half-widths).
    u_bar, u_bar_q
        The bound on |phi_u|, as a double and exactly.
    cholesky : numpy.ndarray
        Lower Cholesky factor of P (floats; sampling of the P-sphere).

    Raises
    ------
    DimensionError
        P, K of the wrong size for the model.
    IllPosedError
        P not symmetric, singular or not positive definite; or the depth and mantissa bits exceed 53.
    """

    def __init__(self, model: FlatModel, gain: Gain, *, max_depth: int = tol.DIRECT_MAX_DEPTH,
                 root_mantissa_bits: int = tol.DIRECT_ROOT_MANTISSA_BITS,
                 high_precision: int = tol.DIRECT_HIGH_PRECISION) -> None:
        if max_depth < 0 or root_mantissa_bits < 1 or max_depth + root_mantissa_bits > 53:
            raise IllPosedError(f"max_depth + root_mantissa_bits: expected at most 53 (exact midpoints), "
                                f"found {max_depth} + {root_mantissa_bits}")
        self.max_depth = max_depth
        self.root_mantissa_bits = root_mantissa_bits
        self.high_precision = high_precision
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
        self.Pinv_diag = inverse_diagonal(self.P_q, f"gain '{gain.name}': P")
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
        self.cholesky = np.linalg.cholesky(P)
        self._gain = gain
        self._kernel_rule: KernelInsideRule | None = None  # built on first use (ray casting needs none)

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
        """z'Pz exactly, for a point of doubles."""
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
        return self.outside(enc)

    def outside(self, enc: Interval) -> bool:
        """Rigorous: the enclosure lies entirely outside [-u_bar, u_bar]."""
        return bool(enc.lo > self._ubar_iv.hi or enc.hi < -self._ubar_iv.hi)

    def inside(self, enc: Interval) -> bool:
        """Rigorous: the enclosure lies within [-u_bar, u_bar]."""
        return bool(enc.lo >= -self._ubar_iv.lo and enc.hi <= self._ubar_iv.lo)

    def box_enclosure(self, lo: np.ndarray, hi: np.ndarray, *, mean_value: bool = False,
                      ) -> tuple[Interval | None, Interval | None, np.ndarray | None]:
        """Rigorous enclosure of phi_u(z, Kz) over the box (natural extension intersected with the
        mean-value form). Returns (enclosure or None when possibly undefined, midpoint enclosure or
        None, magnitudes of the enclosed partial derivatives D_i or None).

        This enclosure proposes; it does not close a leaf (:meth:`inside_leaf` does). The mean-value
        form is skipped when the natural extension already lies within +-u_bar, unless
        ``mean_value`` (the derivative magnitudes are then wanted for a split)."""
        zi = [Interval(arb(float(a)), arb(float(b))) for a, b in zip(lo, hi)]
        env = self._env(zi)
        try:
            nat: Interval | None = eval_interval(self.expr, env)
        except ExprDomainError:
            nat = None
        if nat is not None and self.inside(nat) and not mean_value:
            return nat, None, None
        mid = 0.5 * (lo + hi)  # exact: dyadic endpoints (see max_depth)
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

    def kernel_inside(self, lo: np.ndarray, hi: np.ndarray) -> bool:
        """The trusted kernel's rule for an ``inside`` leaf on the box (its corners read exactly):
        True only if the kernel would accept the leaf (:class:`~verify.direct.leafrule.KernelInsideRule`).

        Raises
        ------
        InputError
            The kernel cannot read this model and gain as a direct certificate.
        """
        if self._kernel_rule is None:
            self._kernel_rule = KernelInsideRule(self.model, self._gain)
        return self._kernel_rule.holds(lo, hi)

    def inside_leaf(self, lo: np.ndarray, hi: np.ndarray) -> tuple[bool, Interval | None, np.ndarray | None]:
        """Whether the box closes as an ``inside`` leaf: this toolkit's enclosure lies within
        +-u_bar (:meth:`box_enclosure`, cheap to reject with) **and** the kernel's own rule accepts
        the box (:meth:`kernel_inside`), the rule the certificate is checked with. The two
        enclosures differ (interval endpoints and a symbolic gradient here, ``arb`` balls and a
        forward-mode gradient in the kernel), and neither contains the other.

        Returns
        -------
        tuple
            ``(inside, pm, mags)``: the verdict, the midpoint enclosure and the derivative
            magnitudes of :meth:`box_enclosure` (for the probes and the split of a box that stays
            open; computed, mean-value form included, whenever the box is not closed).
        """
        enc, pm, mags = self.box_enclosure(lo, hi)
        if enc is None or not self.inside(enc):
            return False, pm, mags
        if self.kernel_inside(lo, hi):
            return True, pm, mags
        if mags is None:  # closed here by the natural extension alone: the derivatives for the split
            _, pm, mags = self.box_enclosure(lo, hi, mean_value=True)
        return False, pm, mags

    def qmin(self, lo: np.ndarray, hi: np.ndarray) -> tuple[arb, np.ndarray]:
        """A rigorous lower bound of min z'Pz over the box (an exact ``arb`` point) and the float
        minimiser estimate z0 used for the tangent-plane bound."""
        z0 = box_qp(self.P, lo, hi)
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
        with ctx.workprec(self.high_precision):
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
        return Counterexample(z=np.array(z, dtype=float), q=float_up(self.q_exact(z)), u_lower=lo_u,
                              u_upper=hi_u, kind=kind)

    # -- root box ------------------------------------------------------------------------------------
    def root_box(self, level: float) -> tuple[np.ndarray, np.ndarray]:
        """Symmetric dyadic box |z_i| <= r_i containing E(P, level), checked exactly."""
        c = Fraction(level)
        r = np.empty(self.n)
        for i in range(self.n):
            need = c * self.Pinv_diag[i]  # r_i^2 must be >= this
            x = math.sqrt(float(need)) * (1 + 1e-12) + 1e-300
            e = math.frexp(x)[1] - self.root_mantissa_bits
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


def box_qp(P: np.ndarray, lo: np.ndarray, hi: np.ndarray, sweeps: int = 60) -> np.ndarray:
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


def lower_below(x: arb) -> float:
    """The largest double strictly below every point of the ball ``x`` (0.0 if that is negative)."""
    lo = x.lower()
    f = float(lo)
    while arb(f) >= lo:
        f = math.nextafter(f, -math.inf)
    return max(f, 0.0)


def check_level(level: float, what: str = "level") -> float:
    """``level`` as a double, checked positive and finite.

    Raises
    ------
    InputError
        Not a number, or not positive and finite (message names ``what``).
    """
    if isinstance(level, bool) or not isinstance(level, (int, float, Fraction)):
        raise InputError(f"{what}: expected a number, found {type(level).__name__}")
    f = float(level)
    if not (math.isfinite(f) and f > 0):
        raise InputError(f"{what}: expected a positive finite number, found {level!r}")
    return f
