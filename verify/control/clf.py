r"""Minimally invasive CLF control (paper Section 3.2.1, eq:CLFgeneral), solved in closed form.

With :math:`z = \phi_x^{-1}(x)` and the certified :math:`P`, the CLF (eq:CLF_original) is
:math:`V_x(x) = z^\top P z`, its gradient by the chain rule (the corrected form of METHOD.md)

.. math::

    \nabla V_x(x) = D(\phi_x^{-1})(x)^\top (P + P^\top)\, \phi_x^{-1}(x),

and the controller solves, at each sample,

.. math::

    u = \arg\min_{|u| \le \bar u} (u - u_d(x))^2 \quad \text{s.t.}\quad a(x) + b(x)\,u \le -\kappa V_x(x),
    \qquad a = \nabla V_x^\top f(x),\ b = \nabla V_x^\top g(x),

with :math:`u_d(x) = \phi_u(z, K_{lqr} z)`. One variable: the feasible set is the interval
:math:`[-\bar u, \bar u]` intersected with the half-line :math:`b u \le -\kappa V - a`, and the
minimiser is :math:`u_d` clipped to it (exact; no QP solver). Inside the certified set
:math:`X_K = \{V_x \le c\}` the nominal law :math:`\mu_K(x) = \phi_u(z, Kz)` is feasible
(:math:`|\mu_K| \le \bar u` by the certificate, and :math:`\dot V \le -\kappa V` by the decay
condition), so the interval is non-empty there; if floating point ever finds it empty the controller
applies :math:`\mu_K(x)` and counts a *fallback*.

Outside :math:`X_K` there is no guarantee: :meth:`CLFController.reset` refuses a start with
:math:`V_x(x_0) > c` (:class:`~verify.control.base.NotApplicableError`).

m > 1 inputs (docs/multi_input.md). The same problem with :math:`u \in \mathbb R^m`,

.. math::

    u = \arg\min_{|u_j| \le \bar u_j} \|u - u_d(x)\|^2 \quad \text{s.t.}\quad
    a(x) + b(x)^\top u \le -\kappa V_x(x), \qquad b_j = \nabla V_x^\top g_j(x),

:math:`u_{d,j} = \phi_{u,j}(z, K_d z)` (:math:`K_d` m x n), is a real QP: a projection onto a box
cut by one half-space. The generated kernel evaluates :math:`a, b, V, u_d`; if :math:`u_d` itself is
feasible it is the minimiser (no solve); otherwise HiGHS's QP solver (:class:`verify.solvers.qp.QPModel`,
Hessian :math:`2I`, cost :math:`-2u_d`, the box as column bounds, the CLF condition as one row)
solves it, and the result is clipped to the box (a no-op up to round-off: the box is the hard
constraint; the CLF row holds to the solver's feasibility tolerance, reported as ``clf_residual``).
An infeasible or failed solve (only outside :math:`X_K` in exact arithmetic) applies :math:`\mu_K(x)`
and counts a fallback, as for one input.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from verify.errors import DomainError, InputError
from verify.model import FlatModel
from verify.model.spec import FLAT_INPUT
from verify.control.codegen import CodeWriter, compile_function
from verify.control.base import (
    CertificateData,
    FastModel,
    _is_zero,
    input_bounds,
    linear_form_source,
    quadratic_form_source,
    require_start_in_level,
)

__all__ = ["PAPER_K_LQR", "CLFController"]

#: The paper's desired-input gain (Section 4.2): u_d = phi_u(z, K_lqr z).
PAPER_K_LQR = (-3.2, -5.5, -4.0)


class CLFController:
    """CLF-QP (eq:CLFgeneral) in closed form.

    Parameters
    ----------
    model
        The flat model.
    certificate
        A verified certificate: ``P``, ``K``, ``kappa`` and the level c of X_K.
    K_desired
        Gain of the desired input u_d = phi_u(z, K_desired z) (the paper's K_lqr; e.g. from
        ``verify.gains.load_gain(model.folder, "lqr", A, B).K``): n numbers, or m rows of n for
        m > 1 inputs.
    kappa
        Decay rate in the CLF constraint; default: the certificate's kappa.
    """

    name = "clf"

    def __init__(self, model: FlatModel, certificate: CertificateData, *, K_desired: Sequence[Any] | np.ndarray,
                 kappa: float | None = None) -> None:
        n, m = model.n, model.m
        certificate.require_model(model)
        if m == 1:
            Kd: np.ndarray = np.asarray(K_desired, dtype=float).reshape(-1)
            if Kd.shape != (n,) or not np.all(np.isfinite(Kd)):
                raise InputError(f"CLF: K_desired: expected {n} finite numbers, found {list(K_desired)}")
        else:
            try:
                Kd = np.asarray(K_desired, dtype=float).reshape(m, n)
            except ValueError:
                Kd = np.full((0,), np.nan)
            if Kd.shape != (m, n) or not np.all(np.isfinite(Kd)):
                raise InputError(f"CLF: K_desired: expected {m} rows of {n} finite numbers, found "
                                 f"{np.asarray(K_desired, dtype=object).tolist()}")
        certificate.require_verified("the CLF controller")
        self.model, self.cert = model, certificate
        self.fast = FastModel(model)
        self.P, self.K, self.Kd = certificate.P, certificate.K, Kd
        self.kappa = certificate.kappa if kappa is None else float(kappa)
        if not self.kappa > 0:
            raise InputError(f"CLF: kappa: expected a positive number, found {self.kappa!r}")
        self.c = certificate.level
        self.m = m
        self.fallbacks = 0
        self.solves = 0
        if m > 1:
            import verify.solvers.qp  # noqa: F401 - loaded here, not inside the first timed step

            self.u_bar: Any = input_bounds(model)
            self._kernel, self._mu = self._build_kernel_multi()
            self._last_m: dict[str, Any] = {}
            return
        self.u_bar = model.u_bar
        self._kernel = self._build_kernel()
        self._last: tuple[float, int, float, float] = (float("nan"), 0, float("nan"), float("nan"))

    def _clf_terms(self, w: CodeWriter) -> tuple[list[str], list[str], list[str]]:
        """Emit z = phi_x_inv(x), ``_V`` = z'Pz, grad V_x(x) and f(x) into ``w`` (for any m); returns
        the variable names of z, of the gradient's entries and of f."""
        m, fm, n = self.model, self.fast, self.model.n
        z = [w.expr(e, fm.xenv) for e in m.phi_x_inv_exprs]
        w.emit(f"_V = {quadratic_form_source(self.P, z)}")
        S = self.P + self.P.T
        wz = [w.assign(linear_form_source(S[i], z)) for i in range(n)]  # ((P + P') z)_i
        J = [[w.expr(e, fm.xenv) for e in row] for row in m.phi_x_inv_jacobian_exprs]  # J[i][j] = dz_i/dx_j
        grad = [w.assign(" + ".join(f"{J[i][j]} * {wz[i]}" for i in range(n))) for j in range(n)]
        f = [w.expr(e, fm.xenv) for e in m.f_exprs]
        return z, grad, f

    def _build_kernel(self) -> Any:
        m, fm = self.model, self.fast
        w = CodeWriter()
        z, grad, f = self._clf_terms(w)
        g = [w.expr(e, fm.xenv) for e in m.g_exprs]
        w.emit(f"_a = {' + '.join(f'{gr} * {fi}' for gr, fi in zip(grad, f))}")
        w.emit(f"_b = {' + '.join(f'{gr} * {gi}' for gr, gi in zip(grad, g))}")
        env = {nm: zi for nm, zi in zip(m.flat_names, z)}
        env[FLAT_INPUT] = "_vd"
        w.emit(f"_vd = {linear_form_source(self.Kd, z)}")
        ud = w.expr(m.phi_u_expr, env)
        ub = self.u_bar
        w.emit(f"_s = {-self.kappa!r} * _V - _a")
        w.emit(f"_lo = {-ub!r}")
        w.emit(f"_hi = {ub!r}")
        w.emit("if _b > 0.0:")
        w.emit("    _q = _s / _b")
        w.emit("    if _q < _hi:")
        w.emit("        _hi = _q")
        w.emit("elif _b < 0.0:")
        w.emit("    _q = _s / _b")
        w.emit("    if _q > _lo:")
        w.emit("        _lo = _q")
        w.emit("elif _s < 0.0:")
        w.emit("    _lo = 1.0")
        w.emit("    _hi = -1.0")
        w.emit("if _lo > _hi:")
        # fallback: the nominal law mu_K (feasible inside X_K in exact arithmetic)
        env2 = {nm: zi for nm, zi in zip(m.flat_names, z)}
        env2[FLAT_INPUT] = "_vk"
        w2 = CodeWriter(prefix="_f")
        mu = w2.expr(m.phi_u_expr, env2)
        w.emit(f"    _vk = {linear_form_source(self.K, z)}")
        for line in w2.lines:
            w.emit("    " + line)
        w.emit(f"    return {mu}, 1, _V, {ud}")
        w.emit(f"_u = {ud}")
        w.emit("if _u < _lo:")
        w.emit("    _u = _lo")
        w.emit("elif _u > _hi:")
        w.emit("    _u = _hi")
        w.emit(f"return _u, 0, _V, {ud}")
        return compile_function("clf_step", fm.xargs, w.lines)

    def _build_kernel_multi(self) -> tuple[Any, Any]:
        """m > 1: ``kernel(*x) -> (s, b, V, u_d)`` with the CLF row ``b'u <= s`` (s = -kappa V - a),
        and ``mu(*x)``, the nominal law mu_K(x) (the fallback)."""
        m, fm = self.model, self.fast
        w = CodeWriter()
        z, grad, f = self._clf_terms(w)
        w.emit(f"_a = {' + '.join(f'{gr} * {fi}' for gr, fi in zip(grad, f))}")
        bs = []
        for j in range(self.m):
            terms = [f"{gr} * {w.expr(row[j], fm.xenv)}" for gr, row in zip(grad, m.g_rows) if not _is_zero(row[j])]
            bs.append(w.assign(" + ".join(terms) if terms else "0.0"))
        env = dict(zip(m.flat_names, z))
        for j, name in enumerate(m.flat_inputs):
            env[name] = w.assign(linear_form_source(self.Kd[j], z))
        ud = [w.expr(e, env) for e in m.phi_u_exprs]
        w.emit(f"return {-self.kappa!r} * _V - _a, ({', '.join(bs)},), _V, ({', '.join(ud)},)")
        kernel = compile_function("clf_terms", fm.xargs, w.lines)
        w = CodeWriter()
        z = [w.expr(e, fm.xenv) for e in m.phi_x_inv_exprs]
        env = dict(zip(m.flat_names, z))
        for j, name in enumerate(m.flat_inputs):
            env[name] = w.assign(linear_form_source(self.K[j], z))
        mu = [w.expr(e, env) for e in m.phi_u_exprs]
        w.emit(f"return ({', '.join(mu)},)")
        return kernel, compile_function("mu_K", fm.xargs, w.lines)

    def solve_qp(self, s: float, b: Sequence[float], ud: Sequence[float]) -> tuple[tuple[float, ...] | None, str]:
        """min ||u - u_d||^2 s.t. b'u <= s, ``|u_j| <= u_bar_j`` (m > 1). Returns (u or None, status):
        ``"inactive"`` (u_d is feasible: the minimiser, no solve), ``"box"`` (b = 0 and s >= 0:
        u_d clipped to the box), ``"optimal"`` (HiGHS; clipped to the box), or the solver's failure
        status (``"infeasible"``...) with None."""
        ub = self.u_bar
        box_ok = all(-u_j <= x_j <= u_j for x_j, u_j in zip(ud, ub))
        if box_ok and sum(bj * xj for bj, xj in zip(b, ud)) <= s:
            return tuple(ud), "inactive"
        if all(bj == 0.0 for bj in b):
            if not s >= 0.0:
                return None, "infeasible"
            return tuple(min(max(x_j, -u_j), u_j) for x_j, u_j in zip(ud, ub)), "box"
        from verify.solvers.qp import QPModel

        self.solves += 1
        mdim = self.m
        ud_a = np.asarray(ud, dtype=float)
        ub_a = np.asarray(ub, dtype=float)
        res = QPModel(np.asarray(b, dtype=float).reshape(1, mdim), [-np.inf], [s], -ub_a, ub_a,
                      Q=2.0 * np.eye(mdim), c=-2.0 * ud_a).solve()
        if res.status != "optimal" or res.x is None or not np.all(np.isfinite(res.x)):
            return None, res.status
        return tuple(float(v) for v in np.clip(res.x, -ub_a, ub_a)), "optimal"

    def V(self, x: Sequence[float]) -> float:
        """V_x(x) = phi_x_inv(x)' P phi_x_inv(x)."""
        return self.fast.V(self.P, x)

    def reset(self, x0: Sequence[float]) -> None:
        """See :meth:`verify.control.base.Controller.reset`."""
        V0 = self.V(x0)
        require_start_in_level("CLF", V0, self.c, "X_K, where the CLF condition has no admissible input guaranteed")
        self.fallbacks = 0
        self.solves = 0
        if self.m > 1:
            self._last_m = {"V": V0, "u_d": [float("nan")] * self.m, "fallback": False, "qp": None,
                            "clf_residual": float("nan")}
            return
        self._last = (float("nan"), 0, V0, float("nan"))

    def step(self, x: Sequence[float]) -> Any:
        """The CLF-QP solution at x (a float; m > 1: a tuple of m floats)."""
        if self.m > 1:
            return self._step_multi(x)
        try:
            r = self._kernel(*x)
        except (ValueError, ZeroDivisionError, OverflowError) as exc:
            raise DomainError(f"CLF: a model map is undefined at x = {list(x)} ({exc})") from None
        self._last = r
        if r[1]:
            self.fallbacks += 1
        return r[0]  # type: ignore[no-any-return]

    def _step_multi(self, x: Sequence[float]) -> tuple[float, ...]:
        try:
            s, b, V, ud = self._kernel(*x)
        except (ValueError, ZeroDivisionError, OverflowError) as exc:
            raise DomainError(f"CLF: a model map is undefined at x = {list(x)} ({exc})") from None
        u, status = self.solve_qp(s, b, ud)
        fallback = u is None
        if u is None:  # the nominal law mu_K (feasible inside X_K in exact arithmetic)
            self.fallbacks += 1
            try:
                u = self._mu(*x)
            except (ValueError, ZeroDivisionError, OverflowError) as exc:
                raise DomainError(f"CLF: a model map is undefined at x = {list(x)} ({exc})") from None
        resid = sum(bj * uj for bj, uj in zip(b, u)) - s
        self._last_m = {"V": V, "u_d": list(ud), "fallback": fallback, "qp": status, "clf_residual": resid}
        return u  # type: ignore[return-value]

    def diagnostics(self) -> dict[str, Any]:
        """See :meth:`verify.control.base.Controller.diagnostics`."""
        if self.m > 1:
            return dict(self._last_m)
        _, fb, V, ud = self._last
        return {"V": V, "u_d": ud, "fallback": bool(fb)}

    def settings(self) -> dict[str, Any]:
        """See :meth:`verify.control.base.Controller.settings`."""
        if self.m > 1:
            return {
                "solver": "QP min ||u - u_d||^2 s.t. the CLF condition and |u_j| <= u_bar_j: u_d when feasible, else "
                          "HiGHS (verify.solvers.qp.QPModel, Clarabel fallback), result clipped to the box",
                "kappa": self.kappa, "K_desired": self.Kd.tolist(), "level": str(self.cert.level_exact),
                "certificate": self.cert.summary(),
            }
        return {
            "solver": "closed form (one variable: u_d clipped to [-u_bar, u_bar] and the CLF half-line)",
            "kappa": self.kappa, "K_desired": self.Kd.tolist(), "level": str(self.cert.level_exact),
            "certificate": self.cert.summary(),
        }
