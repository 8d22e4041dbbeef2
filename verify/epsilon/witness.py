r"""Witnesses: rigorous lower bounds of the error :math:`|\varphi_u/u_s - N|` at points.

:func:`point_error` evaluates one point rigorously (``arb`` for the target, exact rationals for the
network). :class:`Witness` keeps the best such point found by sampling (uniform, corners, the
centre) and local maximisation (L-BFGS-B with the piecewise gradient, scipy imported lazily): the
lower end of the certified bracket, and the refutation of a claimed epsilon.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from fractions import Fraction
from typing import TYPE_CHECKING

import numpy as np

from verify.epsilon.enclosure import BoxEvaluator
from verify.epsilon.inputs import resolve_box
from verify.epsilon.numbers import ExactNumber, arb_exact, exact_value
from verify.errors import DimensionError, DomainError
from verify.network.core import ReluNetwork

if TYPE_CHECKING:  # pragma: no cover
    from verify.model.model import FlatModel

__all__ = ["Witness", "point_error"]


def point_error(
    model: FlatModel,
    net: ReluNetwork,
    point: Sequence[ExactNumber | np.floating],
    *,
    lower: Sequence[ExactNumber] | None = None,
    upper: Sequence[ExactNumber] | None = None,
) -> tuple[Fraction, tuple[Fraction, ...]]:
    """Rigorous lower bound of ``|phi_u/u_scale - N|`` at a point, and the exact point evaluated.

    A float coordinate is read as its shortest decimal (``repr``, what JSON writes), then clipped
    into the box (default: the workspace). The target is enclosed with ``arb``
    (:meth:`FlatModel.target_interval` at the point) and N is evaluated exactly
    (:meth:`ReluNetwork.forward_exact`); the result is the smallest ``|e|`` over the enclosure.

    Parameters
    ----------
    model
        The model.
    net
        Its network.
    point
        One coordinate per network input.
    lower, upper
        The box the point is clipped into (default: the workspace).

    Returns
    -------
    tuple
        ``(error, point)``: a rigorous lower bound of the error at the exact point evaluated, and
        that point (Fractions).

    Raises
    ------
    DimensionError
        When ``point`` does not have one coordinate per network input.
    DomainError
        When phi_u cannot be evaluated at the point.
    """
    lo, hi = resolve_box(model, lower, upper)
    if len(point) != len(lo):
        raise DimensionError(f"point: expected {len(lo)} coordinates, found {len(point)}")
    xq = []
    for i, v in enumerate(point):
        q = Fraction(repr(float(v))) if isinstance(v, (float, np.floating)) else exact_value(v, f"point[{i}]")
        xq.append(min(max(q, lo[i]), hi[i]))
    t = model.target_interval(xq, xq)
    n = net.forward_exact(xq)
    tlo, thi = arb_exact(t.lo), arb_exact(t.hi)
    err = max(tlo - n, n - thi, Fraction(0))
    return err, tuple(xq)


class Witness:
    """The best rigorous witness so far: a point of the box and a rigorous lower bound of the error there.

    Parameters
    ----------
    model, net
        The model and its network.
    ev
        The evaluator of ``model``, ``net`` (its float error and gradients steer the ascent).
    lo, hi
        The box, exact.

    Attributes
    ----------
    value
        Rigorous lower bound of the error at ``point`` (:func:`point_error`); 0 before any offer.
    point
        The witness (its JSON decimals are the exact point evaluated); the box centre at first.
    value_f
        ``float(value)``.
    """

    def __init__(self, model: FlatModel, net: ReluNetwork, ev: BoxEvaluator, lo: list[Fraction], hi: list[Fraction]) -> None:
        self.model, self.net, self.ev = model, net, ev
        self.lo, self.hi = lo, hi
        # nearest doubles: a coordinate on the boundary is read back (repr) as the exact endpoint
        self.lo_f = np.array([float(x) for x in lo])
        self.hi_f = np.array([float(x) for x in hi])
        self.value = Fraction(0)
        self.point: tuple[float, ...] = tuple(float((a + b) / 2) for a, b in zip(lo, hi))
        self.value_f = 0.0

    def offer(self, x: np.ndarray) -> bool:
        """Evaluate x rigorously and keep it if it beats the current witness."""
        x = np.clip(np.asarray(x, dtype=float), self.lo_f, self.hi_f)
        try:
            err, xq = point_error(self.model, self.net, list(x), lower=self.lo, upper=self.hi)
        except DomainError:
            return False
        if err > self.value:
            self.value = err
            self.point = tuple(float(v) for v in xq)
            self.value_f = float(err)
            return True
        return False

    def _fun(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        ev = self.ev
        X = x[None, :]
        vm, _, gm, _ = ev.prog.eval_np(X, np.zeros_like(X))
        e = float(vm[0]) / ev.us_f - float(ev.net.forward(x))
        if not math.isfinite(e):
            return 0.0, np.zeros_like(x)
        g = gm[0] / ev.us_f - ev.net_grad(x)
        s = 1.0 if e >= 0 else -1.0
        return -abs(e), -s * g

    def ascend(self, starts: np.ndarray, *, maxiter: int = 60) -> None:
        """Local maximisation of |e| from each start (L-BFGS-B in the box), then offer the result."""
        from scipy.optimize import minimize

        bounds = list(zip(self.lo_f, self.hi_f))
        for x0 in np.atleast_2d(starts):
            try:
                res = minimize(self._fun, np.clip(x0, self.lo_f, self.hi_f), jac=True, method="L-BFGS-B",
                               bounds=bounds, options={"maxiter": maxiter})
                x = res.x
            except (ValueError, FloatingPointError):  # pragma: no cover - defensive
                x = x0
            self.offer(x)
            self.offer(x0)

    def initial(self, rng: np.random.Generator, *, samples: int = 20000, starts: int = 8) -> None:
        """Samples (uniform, corners, face centres), then local ascent from the best few."""
        d = self.lo_f.size
        lo, hi = self.lo_f, self.hi_f
        parts = [rng.uniform(lo, hi, size=(samples, d)), ((lo + hi) / 2)[None, :]]
        if d <= 12:
            idx = np.arange(2**d)[:, None] >> np.arange(d)[None, :] & 1
            parts.append(np.where(idx == 1, hi, lo))
        X = np.vstack(parts)
        e = np.abs(self.ev.error_np(X))
        e = np.where(np.isfinite(e), e, -1.0)
        order = np.argsort(-e)
        chosen: list[np.ndarray] = []
        scale = hi - lo
        for i in order:
            if len(chosen) >= starts:
                break
            x = X[i]
            if all(np.max(np.abs(x - c) / scale) > 0.05 for c in chosen):
                chosen.append(x)
        self.offer(X[order[0]])
        self.ascend(np.array(chosen))
