r"""Rigorous enclosures of the error :math:`g = \varphi_u/u_s - N` over a box (the leaves of the
certified tree), and their floating-point imitation that steers the search.

On a box :math:`B = [m - r, m + r]`, Lebourg's mean-value theorem for the locally Lipschitz
:math:`g` and :math:`\partial_C g \subseteq \nabla t(B) - \partial_C N(B)` give

.. math::
    \sup_{x \in B} |g(x)| \;\le\; |g(m)| + \sum_i \big|\, [\nabla t]_i(B) - [\partial_C N]_i(B) \,\big|\, r_i ,

with :math:`\nabla t(B)` the forward-mode enclosure of :mod:`verify.epsilon.program` and
:math:`\partial_C N(B)` the interval Clarke enclosure of the network (a ReLU whose pre-activation
may change sign on :math:`B` has derivative in :math:`[0, 1]`). :class:`BoxEvaluator` computes

* :meth:`~BoxEvaluator.bounds_np`: the float imitation, for many boxes at once (bound, :math:`|g(m)|`
  and the terms :math:`|dg_i| r_i` that choose the split);
* :meth:`~BoxEvaluator.leaf_bound_arb`: the rigorous bound, the kernel's operations at the
  kernel's precision, with a Clarke enclosure (phase pattern from
  :meth:`~BoxEvaluator.clarke_patterns`, decided with a tolerance so that every phase proven here
  is proven by the kernel's exact bounds) and a network evaluation that are never tighter than
  the kernel's.

:func:`leaf_bound` is the one-box entry point.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from fractions import Fraction
from typing import TYPE_CHECKING

import numpy as np
from flint import arb, ctx, fmpq

from verify.epsilon.inputs import check_pair
from verify.epsilon.numbers import ExactNumber, arb_exact, arb_of, exact_value
from verify.epsilon.program import EnclosureUndefined, Program
from verify.network.core import ReluNetwork
from verify.numeric.rounding import float_up
from verify.numeric.tolerances import EPSILON_CLARKE_STABLE_TOL, EPSILON_KERNEL_PREC

if TYPE_CHECKING:  # pragma: no cover
    from verify.model.model import FlatModel

__all__ = ["BoxEvaluator", "leaf_bound"]


class BoxEvaluator:
    """Mean-value enclosures of ``g = phi_u/u_scale - N`` over boxes, vectorised (float steering)
    and rigorous (arb, one box at a time).

    Parameters
    ----------
    model
        The model (its target ``phi_u/u_scale``).
    net
        The network, inputs in the model's order (not checked here: see
        :func:`verify.epsilon.inputs.check_pair`).
    prec
        ``arb`` working precision (bits) of the rigorous evaluation: the kernel's.
    clarke_tol
        Default tolerance of :meth:`clarke_patterns`.

    Attributes
    ----------
    model, net
        As given.
    d
        Number of network inputs.
    prog
        The compiled target (:class:`~verify.epsilon.program.Program`).
    us, us_f
        ``u_scale``, exact and as a double.
    W, b
        The network's weights and biases as float arrays; ``Wa``, ``ba`` the same as ``arb``.
    """

    def __init__(self, model: FlatModel, net: ReluNetwork, *, prec: int = EPSILON_KERNEL_PREC,
                 clarke_tol: float = EPSILON_CLARKE_STABLE_TOL) -> None:
        self.model = model
        self.net = net
        self.d = net.n_inputs
        self.prec = prec
        self.clarke_tol = clarke_tol
        self.prog = Program(model.phi_u_expr, model.network_inputs)
        self.us = model.u_scale_exact
        self.us_f = float(self.us)
        self.W = [np.asarray(w, dtype=float) for w in net.weights]
        self.b = [np.asarray(b, dtype=float) for b in net.biases]
        with ctx.workprec(self.prec):
            self.Wa = [[[arb(float(x)) for x in row] for row in W] for W in self.W]
            self.ba = [[arb(float(x)) for x in b] for b in self.b]
            self.us_a = arb_of(self.us)
        self.half = arb(fmpq(1, 2), fmpq(1, 2))
        self._clarke_cache: dict[bytes, list[arb]] = {}

    # -- floats ----------------------------------------------------------------------------------
    def target_np(self, X: np.ndarray) -> np.ndarray:
        """phi_u/u_scale at rows X (NaN where undefined)."""
        v = self.prog.eval_np(np.atleast_2d(X), None)[0]
        return v / self.us_f

    def error_np(self, X: np.ndarray) -> np.ndarray:
        """phi_u/u_scale - N at rows X (floats; NaN where phi_u is undefined)."""
        X = np.atleast_2d(X)
        return self.target_np(X) - self.net.forward(X)

    def clarke_np(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ball (mid, rad) of the Clarke gradient enclosure of N over each box, (N, d) each."""
        N = lo.shape[0]
        ilo, ihi = lo, hi
        Jm: np.ndarray | None = None
        Jr: np.ndarray | None = None
        L = len(self.W)
        for k, (W, b) in enumerate(zip(self.W, self.b)):
            Wp, Wn = np.maximum(W, 0.0), np.minimum(W, 0.0)
            plo = ilo @ Wp.T + ihi @ Wn.T + b
            phi = ihi @ Wp.T + ilo @ Wn.T + b
            if Jm is None or Jr is None:
                Km = np.broadcast_to(W, (N,) + W.shape)
                Kr = np.zeros_like(Km)
            else:
                Km = np.einsum("rm,nmc->nrc", W, Jm)
                Kr = np.einsum("rm,nmc->nrc", np.abs(W), Jr)
            if k == L - 1:
                return Km[:, 0, :], Kr[:, 0, :]
            act, dead = plo > 0, phi <= 0
            sm = np.where(act, 1.0, np.where(dead, 0.0, 0.5))[..., None]
            sr = np.where(act | dead, 0.0, 0.5)[..., None]
            Jm = sm * Km
            Jr = sm * Kr + sr * (np.abs(Km) + Kr)
            ilo, ihi = np.maximum(plo, 0.0), np.maximum(phi, 0.0)
        raise AssertionError("unreachable")  # pragma: no cover

    def bounds_np(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Float imitation of the kernel's leaf enclosure for boxes (N, d): (bound, |g(m)|, terms
        |dg_i| r_i of shape (N, d), the radius of the target's gradient ball over each box (N, d),
        divided by u_scale). NaN bound where phi_u may be undefined."""
        mid = (lo + hi) / 2
        rad = (hi - lo) / 2
        vm = self.prog.eval_np(mid, None)[0] / self.us_f
        gmid = np.abs(vm - self.net.forward(mid))
        _, _, gm, gr = self.prog.eval_np(mid, rad)
        gm, gr = gm / self.us_f, gr / self.us_f
        nm, nr = self.clarke_np(lo, hi)
        terms = (np.abs(gm - nm) + gr + nr) * rad
        bound = gmid + terms.sum(axis=1)
        bound = np.where(np.isfinite(bound), bound, np.nan)
        return bound, gmid, terms, gr

    # -- rigorous --------------------------------------------------------------------------------
    def clarke_patterns(self, lo: np.ndarray, hi: np.ndarray, tol: float | None = None) -> np.ndarray:
        """Per box (rows of ``lo``, ``hi``) and hidden neuron: 1 proven active, 0 proven inactive,
        2 unstable, decided in floating point with a relative tolerance (``tol``, default
        ``self.clarke_tol``) that makes every proven phase also proven by the kernel's exact bounds
        (a neuron near zero counts as unstable)."""
        if tol is None:
            tol = self.clarke_tol
        N = lo.shape[0]
        ilo, ihi = lo, hi
        out = []
        for W, b in zip(self.W[:-1], self.b[:-1]):
            Wp, Wn = np.maximum(W, 0.0), np.minimum(W, 0.0)
            plo = ilo @ Wp.T + ihi @ Wn.T + b
            phi = ihi @ Wp.T + ilo @ Wn.T + b
            size = np.maximum(np.abs(ilo), np.abs(ihi)) @ np.abs(W).T + np.abs(b)
            t = tol * size + 1e-300
            code = np.full((N, W.shape[0]), 2, dtype=np.int8)
            code[plo > t] = 1
            code[phi < -t] = 0
            out.append(code)
            # outward by the tolerance: the kernel's exact bounds lie inside
            ilo, ihi = np.maximum(plo - t, 0.0), np.maximum(phi + t, 0.0)
        return np.hstack(out) if out else np.zeros((N, 0), dtype=np.int8)

    def clarke_arb(self, pattern: bytes) -> list[arb]:
        """The kernel's Clarke enclosure for a given phase pattern (cached): rows of the Jacobian
        multiplied layer by layer, a row scaled by 1, 0 or the ball [0, 1]."""
        hit = self._clarke_cache.get(pattern)
        if hit is not None:
            return hit
        d = self.d
        J: list[list[arb]] | None = None
        pos = 0
        L = len(self.Wa)
        with ctx.workprec(self.prec):
            for k in range(L):
                Wa = self.Wa[k]
                if J is None:
                    Jk = [list(row) for row in Wa]
                else:
                    Jk = [[sum((Wa[r][m] * J[m][c] for m in range(len(J))), arb(0)) for c in range(d)] for r in range(len(Wa))]
                if k == L - 1:
                    self._clarke_cache[pattern] = Jk[0]
                    return Jk[0]
                for r in range(len(Jk)):
                    s = pattern[pos + r]
                    if s == 0:
                        Jk[r] = [arb(0)] * d
                    elif s == 2:
                        Jk[r] = [self.half * v for v in Jk[r]]
                pos += len(Jk)
                J = Jk
        raise AssertionError("unreachable")  # pragma: no cover

    def net_mid_arb(self, x: Sequence[arb]) -> arb:
        """An enclosure of N at the point x (arb balls, outward)."""
        h = list(x)
        L = len(self.Wa)
        for k in range(L):
            nxt = []
            for row, bj in zip(self.Wa[k], self.ba[k]):
                s = bj
                for w, v in zip(row, h):
                    s += w * v
                if k < L - 1:
                    if s < 0:
                        s = arb(0)
                    elif not s > 0:
                        s = arb(0).union(s)
                nxt.append(s)
            h = nxt
        return h[0]

    def leaf_bound_arb(self, lo: Sequence[fmpq], hi: Sequence[fmpq], pattern: bytes) -> arb:
        """Rigorous upper bound of |g| over the box with exact endpoints ``lo``, ``hi``: the
        kernel's enclosure, with a Clarke enclosure (for the phase ``pattern`` of
        :meth:`clarke_patterns`) and a network evaluation that are never tighter. Raises
        :class:`~verify.epsilon.program.EnclosureUndefined` where the kernel's domain checks may fail."""
        with ctx.workprec(self.prec):
            mid = [arb((a + b) / 2) for a, b in zip(lo, hi)]
            env_m = [v.union(v) for v in mid]
            vm, _ = self.prog.eval_arb(env_m, False)
            gm = vm / self.us_a - self.net_mid_arb(mid)
            env = [arb(a).union(arb(b)) for a, b in zip(lo, hi)]
            _, gphi = self.prog.eval_arb(env, True)
            gn = self.clarke_arb(pattern)
            ub = abs(gm)
            for i in range(self.d):
                ub += abs(gphi[i] / self.us_a - gn[i]) * arb((hi[i] - lo[i]) / 2)
            if not ub.is_finite():
                raise EnclosureUndefined("enclosure not finite")
            return ub

    def leaf_bound_box(self, lo: Sequence[Fraction], hi: Sequence[Fraction]) -> arb:
        """:meth:`leaf_bound_arb` for one box given by Fractions."""
        pat = self.clarke_patterns(np.array([[float(x) for x in lo]]), np.array([[float(x) for x in hi]]))[0].tobytes()
        return self.leaf_bound_arb([fmpq(x.numerator, x.denominator) for x in lo], [fmpq(x.numerator, x.denominator) for x in hi], pat)

    # -- points ----------------------------------------------------------------------------------
    def net_grad(self, x: np.ndarray) -> np.ndarray:
        """Gradient of N at x on the activation cell of x (one point)."""
        J = np.eye(self.d)
        h = x
        for W, b in zip(self.W[:-1], self.b[:-1]):
            pre = W @ h + b
            on = (pre > 0).astype(float)
            J = on[:, None] * (W @ J)
            h = np.maximum(pre, 0.0)
        return (self.W[-1] @ J)[0]


def leaf_bound(model: FlatModel, net: ReluNetwork, lower: Sequence[ExactNumber], upper: Sequence[ExactNumber]) -> float:
    """The rigorous mean-value bound of ``|phi_u/u_scale - N|`` over one box.

    Parameters
    ----------
    model
        The model.
    net
        Its network (inputs in the model's order).
    lower, upper
        The box, one exact number per network input (floats are their binary value).

    Returns
    -------
    float
        The bound of :meth:`BoxEvaluator.leaf_bound_box`, rounded up to a double; ``inf`` where
        phi_u may be undefined on the box.

    Raises
    ------
    InputError, DimensionError
        A network that does not match the model, or a malformed bound.
    """
    check_pair(model, net)
    lo = [exact_value(x, f"lower[{i}]") for i, x in enumerate(lower)]
    hi = [exact_value(x, f"upper[{i}]") for i, x in enumerate(upper)]
    try:
        ub = BoxEvaluator(model, net).leaf_bound_box(lo, hi)
    except EnclosureUndefined:
        return math.inf
    return float_up(arb_exact(ub.upper()))
