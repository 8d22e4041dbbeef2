r"""The target :math:`\varphi_u` compiled to straight-line code with forward-mode derivatives,
evaluated over boxes in two arithmetics: the floating-point imitation that steers the box search,
and the rigorous ``arb`` evaluation that the published bound rests on.

Why a compiler of its own
-------------------------
The model's evaluators (:mod:`verify.model.evaluate`) walk the expression tree for values only:
``eval_numpy`` at points, ``eval_interval`` with inf-sup intervals. The error bound needs, over
each of tens of thousands of boxes, the value *and* the gradient of :math:`\varphi_u` with the
derivative rules and the ball operations of the trusted kernel
(:meth:`verify.check.kernel.Certificate.check_epsilon` evaluates ``arb`` midpoint-radius balls,
not inf-sup intervals), so that the bound computed here is never tighter than the one the kernel
recomputes. :class:`Program` does this: the tree is flattened once into a list of operations
(shared subtrees once, operands referred to by position), then

* :meth:`Program.eval_np` runs them on numpy arrays of balls (midpoint, radius) in doubles, for
  ``N`` boxes at once: value and gradient, each a ball. Not rigorous (round to nearest): it only
  decides where to split.
* :meth:`Program.eval_arb` runs them with ``arb`` balls on one box: the kernel's operations, in the
  kernel's order, at the caller's working precision. Rigorous; where one of the kernel's domain
  checks could fail (a denominator or ``cos`` that may vanish, ``sqrt``/``log`` of a ball reaching
  0, ``asin``/``acos`` outside (-1, 1), a non-finite enclosure) it raises
  :class:`EnclosureUndefined`.

Derivative rules (forward mode, :math:`a' = \nabla a`): :math:`(ab)' = a b' + b a'`,
:math:`(a/b)' = (a' - (a/b) b')/b`, :math:`(a^k)' = k a^{k-1} a'` and
:math:`f(a)' = f'(a)\, a'` with :math:`f'` the kernel's (``tan' = 1 + tan^2``,
``sec' = sec \cdot sin / cos``, ``asin' = 1/\sqrt{1 - a^2}``, ...).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from fractions import Fraction
from typing import Any

import numpy as np
from flint import arb

from verify.epsilon.numbers import arb_of
from verify.errors import InputError
from verify.model.expr import Add, Call, Div, Expr, Mul, Neg, Num, Pow, Sub, Var

__all__ = ["EnclosureUndefined", "Program"]


class EnclosureUndefined(Exception):
    """The rigorous enclosure may be undefined on the box (a domain check of the kernel may fail).

    Not a :class:`~verify.errors.DomainError`: it says only that this box is too wide to prove the
    target defined; the box search bisects it (and reports a DomainError if bisection cannot help).
    """


_MONO = {
    "sqrt": np.sqrt, "asin": np.arcsin, "acos": np.arccos, "atan": np.arctan, "exp": np.exp, "log": np.log,
}


class Program:
    """phi_u compiled to straight-line code (shared subtrees once), evaluated with the derivative
    rules of the kernel's ``evaluate``: numpy ball arithmetic in doubles (midpoint, radius; an
    imitation of ``arb``, not rigorous) or ``arb`` (rigorous).

    Parameters
    ----------
    expr
        The expression (in practice ``model.phi_u_expr``).
    inputs
        The variable names, in the order of the coordinates of the boxes evaluated (the network
        inputs).

    Attributes
    ----------
    d
        Number of inputs.
    ops
        The operations in evaluation order: ``("num", value)``, ``("var", i)``, ``("neg", k)``,
        ``("pow", k, exponent)``, ``(tag, k, l)`` for ``add``/``sub``/``mul``/``div`` and
        ``("call", func, k)``, operands ``k``, ``l`` being earlier positions.

    Raises
    ------
    InputError
        When the expression uses a variable that is not among ``inputs``.
    """

    def __init__(self, expr: Expr, inputs: Sequence[str]) -> None:
        self.d = len(inputs)
        self.ops: list[tuple[Any, ...]] = []
        index: dict[int, int] = {}
        pos = {n: i for i, n in enumerate(inputs)}

        def go(e: Expr) -> int:
            k = id(e)
            if k in index:
                return index[k]
            if isinstance(e, Num):
                op: tuple[Any, ...] = ("num", Fraction(e.value))
            elif isinstance(e, Var):
                if e.name not in pos:
                    raise InputError(f"phi_u: variable '{e.name}' is not a network input")
                op = ("var", pos[e.name])
            elif isinstance(e, Neg):
                op = ("neg", go(e.arg))
            elif isinstance(e, Pow):
                op = ("pow", go(e.base), int(e.exponent))
            elif isinstance(e, (Add, Sub, Mul, Div)):
                tag = {Add: "add", Sub: "sub", Mul: "mul", Div: "div"}[type(e)]
                op = (tag, go(e.left), go(e.right))
            elif isinstance(e, Call):
                op = ("call", e.func, go(e.arg))
            else:  # pragma: no cover
                raise TypeError(f"not an expression: {e!r}")
            self.ops.append(op)
            index[k] = len(self.ops) - 1
            return index[k]

        go(expr)

    # -- numpy balls ---------------------------------------------------------------------------
    def eval_np(self, mid: np.ndarray, rad: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Value ball (m, r) of shape (N,) and gradient balls (gm, gr) of shape (N, d) over the
        boxes ``mid +- rad`` (``rad=None``: points, value only, gradients zero). NaN marks boxes
        where a domain check fails."""
        N, d = mid.shape
        grad = rad is not None
        Z = np.zeros(N)
        ZG = np.zeros((N, d)) if grad else np.zeros((N, 0))
        vals: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []

        def mul(am: Any, ar: Any, bm: Any, br: Any) -> tuple[Any, Any]:
            return am * bm, np.abs(am) * br + np.abs(bm) * ar + ar * br

        def div(am: Any, ar: Any, bm: Any, br: Any) -> tuple[Any, Any]:
            bad = ~(np.abs(bm) > br)
            al, ah, bl, bh = am - ar, am + ar, bm - br, bm + br
            with np.errstate(all="ignore"):
                q = np.stack(np.broadcast_arrays(al / bl, al / bh, ah / bl, ah / bh))
            lo_, hi_ = q.min(axis=0), q.max(axis=0)
            m_, r_ = (lo_ + hi_) / 2, (hi_ - lo_) / 2
            return np.where(bad, np.nan, m_), np.where(bad, np.nan, r_)

        def mono(f: Callable[[Any], Any], am: Any, ar: Any, inc: bool = True) -> tuple[Any, Any]:
            a, b = f(am - ar), f(am + ar)
            lo_, hi_ = (a, b) if inc else (b, a)
            return (lo_ + hi_) / 2, (hi_ - lo_) / 2

        def trig(kind: str, am: Any, ar: Any) -> tuple[Any, Any]:
            f = np.sin if kind == "sin" else np.cos
            lo_x, hi_x = am - ar, am + ar
            a, b = f(lo_x), f(hi_x)
            lo_, hi_ = np.minimum(a, b), np.maximum(a, b)
            shift = np.pi / 2 if kind == "sin" else 0.0  # maxima at shift + 2k pi, minima at shift + pi + 2k pi
            kmax = np.ceil((lo_x - shift) / (2 * np.pi))
            has_max = shift + 2 * np.pi * kmax <= hi_x
            kmin = np.ceil((lo_x - shift - np.pi) / (2 * np.pi))
            has_min = shift + np.pi + 2 * np.pi * kmin <= hi_x
            hi_ = np.where(has_max, 1.0, hi_)
            lo_ = np.where(has_min, -1.0, lo_)
            return (lo_ + hi_) / 2, (hi_ - lo_) / 2

        with np.errstate(all="ignore"):
            for op in self.ops:
                tag = op[0]
                if tag == "num":
                    v = (np.full(N, float(op[1])), Z, ZG, ZG)
                elif tag == "var":
                    i = op[1]
                    if grad:
                        gm = np.zeros((N, d))
                        gm[:, i] = 1.0
                        v = (mid[:, i], rad[:, i], gm, ZG)  # type: ignore[index]
                    else:
                        v = (mid[:, i], Z, ZG, ZG)
                elif tag == "neg":
                    am, ar, gm, gr = vals[op[1]]
                    v = (-am, ar, -gm, gr)
                elif tag in ("add", "sub", "mul", "div"):
                    am, ar, agm, agr = vals[op[1]]
                    bm, br, bgm, bgr = vals[op[2]]
                    if tag in ("add", "sub"):
                        s = 1.0 if tag == "add" else -1.0
                        v = (am + s * bm, ar + br, agm + s * bgm, agr + bgr)
                    elif tag == "mul":
                        m_, r_ = mul(am, ar, bm, br)
                        gm, gr = ZG, ZG
                        if grad:  # (ab)' = a b' + b a'
                            x1m, x1r = mul(am[:, None], ar[:, None], bgm, bgr)
                            x2m, x2r = mul(bm[:, None], br[:, None], agm, agr)
                            gm, gr = x1m + x2m, x1r + x2r
                        v = (m_, r_, gm, gr)
                    else:
                        m_, r_ = div(am, ar, bm, br)
                        gm, gr = ZG, ZG
                        if grad:  # (a/b)' = (a' - (a/b) b') / b
                            ym, yr = mul(m_[:, None], r_[:, None], bgm, bgr)
                            gm, gr = div(agm - ym, agr + yr, bm[:, None], br[:, None])
                        v = (m_, r_, gm, gr)
                elif tag == "pow":
                    am, ar, agm, agr = vals[op[1]]
                    k = op[2]
                    if k == 0:
                        v = (np.ones(N), Z, np.zeros_like(agm), np.zeros_like(agr))
                    else:
                        pm, pr = am, ar
                        for _ in range(k - 2):
                            pm, pr = mul(pm, pr, am, ar)
                        vm, vr = mul(pm, pr, am, ar) if k >= 2 else (am, ar)
                        dm, dr = (pm * k, pr * k) if k >= 2 else (np.full(N, float(k)), Z)
                        if grad:
                            gm, gr = mul(dm[:, None], dr[:, None], agm, agr)
                            v = (vm, vr, gm, gr)
                        else:
                            v = (vm, vr, ZG, ZG)
                else:  # call
                    f = op[1]
                    am, ar, agm, agr = vals[op[2]]
                    lo_a, hi_a = am - ar, am + ar
                    bad = np.zeros(N, dtype=bool)
                    if f in ("sin", "cos"):
                        vm, vr = trig(f, am, ar)
                        om, orr = trig("cos" if f == "sin" else "sin", am, ar)
                        dm, dr = (om, orr) if f == "sin" else (-om, orr)
                    elif f in ("tan", "sec"):
                        cm, cr = trig("cos", am, ar)
                        sm, sr = trig("sin", am, ar)
                        bad = ~(np.abs(cm) > cr)
                        if f == "tan":
                            vm, vr = div(sm, sr, cm, cr)
                            dm, dr = mul(vm, vr, vm, vr)
                            dm = dm + 1.0
                        else:
                            vm, vr = div(np.ones(N), Z, cm, cr)
                            tm, tr = mul(vm, vr, sm, sr)
                            dm, dr = div(tm, tr, cm, cr)
                    elif f in ("asin", "acos"):
                        bad = ~((lo_a > -1) & (hi_a < 1))
                        vm, vr = mono(_MONO[f], am, ar, inc=(f == "asin"))
                        sqm, sqr = mul(am, ar, am, ar)
                        sm, sr = mono(np.sqrt, 1.0 - sqm, sqr)
                        dm, dr = div(np.full(N, 1.0 if f == "asin" else -1.0), Z, sm, sr)
                    elif f == "atan":
                        vm, vr = mono(np.arctan, am, ar)
                        sqm, sqr = mul(am, ar, am, ar)
                        dm, dr = div(np.ones(N), Z, 1.0 + sqm, sqr)
                    elif f == "sqrt":
                        bad = ~(lo_a > 0)
                        vm, vr = mono(np.sqrt, am, ar)
                        dm, dr = div(np.ones(N), Z, 2.0 * vm, 2.0 * vr)
                    elif f == "exp":
                        vm, vr = mono(np.exp, am, ar)
                        dm, dr = vm, vr
                    elif f == "log":
                        bad = ~(lo_a > 0)
                        vm, vr = mono(np.log, am, ar)
                        dm, dr = div(np.ones(N), Z, am, ar)
                    else:  # pragma: no cover
                        raise ValueError(f"unknown function {f}")
                    vm = np.where(bad, np.nan, vm)
                    if grad:
                        gm, gr = mul(dm[:, None], dr[:, None], agm, agr)
                        v = (vm, vr, gm, gr)
                    else:
                        v = (vm, vr, ZG, ZG)
                vals.append(v)
        return vals[-1]

    # -- arb (rigorous) -------------------------------------------------------------------------
    def eval_arb(self, env: Sequence[arb], grad: bool) -> tuple[arb, list[arb]]:
        """Value and gradient enclosures with the kernel's operations (``env``: one ball per
        input). Raises :class:`EnclosureUndefined` where the kernel's domain checks would fail."""
        d = self.d
        zero = [arb(0)] * d
        vals: list[tuple[arb, list[arb]]] = []
        for op in self.ops:
            tag = op[0]
            if tag == "num":
                v: tuple[arb, list[arb]] = (arb_of(op[1]), zero)
            elif tag == "var":
                i = op[1]
                v = (env[i], [arb(int(i == j)) for j in range(d)] if grad else zero)
            elif tag == "neg":
                a, ga = vals[op[1]]
                v = (-a, [-x for x in ga])
            elif tag == "pow":
                a, ga = vals[op[1]]
                k = op[2]
                if k == 0:
                    v = (arb(1), zero)
                else:
                    p = a
                    for _ in range(k - 2):
                        p = p * a
                    vk = p * a if k >= 2 else a
                    dk = (p if k >= 2 else arb(1)) * k
                    v = (vk, [dk * x for x in ga] if grad else zero)
            elif tag in ("add", "sub", "mul", "div"):
                a, ga = vals[op[1]]
                b, gb = vals[op[2]]
                if tag == "add":
                    v = (a + b, [x + y for x, y in zip(ga, gb)] if grad else zero)
                elif tag == "sub":
                    v = (a - b, [x - y for x, y in zip(ga, gb)] if grad else zero)
                elif tag == "mul":
                    v = (a * b, [a * y + b * x for x, y in zip(ga, gb)] if grad else zero)
                else:
                    if not (b > 0 or b < 0):
                        raise EnclosureUndefined("a denominator may vanish")
                    q = a / b
                    v = (q, [(x - q * y) / b for x, y in zip(ga, gb)] if grad else zero)
            else:
                f = op[1]
                a, ga = vals[op[2]]
                if f == "sin":
                    val, dv = a.sin(), a.cos()
                elif f == "cos":
                    val, dv = a.cos(), -a.sin()
                elif f in ("tan", "sec"):
                    c = a.cos()
                    if not (c > 0 or c < 0):
                        raise EnclosureUndefined(f"{f}: cos may vanish")
                    val = a.sin() / c if f == "tan" else 1 / c
                    dv = 1 + val * val if f == "tan" else val * a.sin() / c
                elif f in ("asin", "acos"):
                    if not (a > -1 and a < 1):
                        raise EnclosureUndefined(f"{f}: argument may leave (-1, 1)")
                    s = (1 - a * a).sqrt()
                    val, dv = (a.asin(), 1 / s) if f == "asin" else (a.acos(), -1 / s)
                elif f == "atan":
                    val, dv = a.atan(), 1 / (1 + a * a)
                elif f == "sqrt":
                    if not a > 0:
                        raise EnclosureUndefined("sqrt: argument may reach 0")
                    val = a.sqrt()
                    dv = 1 / (2 * val)
                elif f == "exp":
                    val = a.exp()
                    dv = val
                elif f == "log":
                    if not a > 0:
                        raise EnclosureUndefined("log: argument may reach 0")
                    val, dv = a.log(), 1 / a
                else:  # pragma: no cover
                    raise ValueError(f"unknown function {f}")
                if not val.is_finite():
                    raise EnclosureUndefined(f"{f}: enclosure not finite")
                v = (val, [dv * x for x in ga] if grad else zero)
            vals.append(v)
        return vals[-1]
