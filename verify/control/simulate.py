r"""Closed-loop simulation on the true nonlinear plant, with per-step controller timing.

Plant. :math:`\dot x = f(x) + g(x)u` (the model's own expressions, not a linearisation), integrated
between samples by scipy's DOP853 (8th-order Dormand-Prince) with ``rtol = 1e-10``,
``atol = 1e-12``; the input is held constant over each period (zero-order hold).

Loop. At :math:`t_k = k\,dt`, the controller's ``step(x_k)`` returns :math:`u_k`; only that call is
timed (``time.perf_counter``); integration, logging and diagnostics are outside the timed region.
The cyclic garbage collector is paused during the loop (collected before it): collections triggered
by the integrator's allocations would otherwise land, at random, inside timed steps.

Inputs. With m > 1 inputs the controller returns m inputs per step, held together; ``u`` is then
(N x m), ``u_bar`` the per-input bounds, and ``constraint_ok`` means ``|u_j| <= u_bar_j`` for every
j and k. Single-input results are unchanged (``u`` of shape (N,), ``u_bar`` a float).

Cases (Quad1D, paper Section 4.2): case 1 :math:`x_0 = [-2, -0.5, 0.085]`, case 2
:math:`x_0 = [-10, -0.15, 0]`. Default final times (:data:`DEFAULT_T_FINAL`) are long enough for every
controller to meet the convergence test :math:`\|x(T)\|_\infty \le 0.05 \|x(0)\|_\infty` (the ERG is
the slowest: its reference moves only as fast as the margin allows).
"""

from __future__ import annotations

from verify.control.constants import CONTROLLERS, DEFAULT_DT, DEFAULT_MPC_STEP, DEFAULT_T_FINAL

import gc
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from verify.errors import DomainError, InputError
from verify.control.base import Controller, FastModel, input_bounds, input_names

__all__ = [
    "CASES", "CONTROLLERS", "DEFAULT_DT", "DEFAULT_MPC_STEP", "DEFAULT_T_FINAL", "PLANT_ATOL", "PLANT_RTOL",
    "SimulationResult", "build_controller", "case_state", "run", "simulate",
]

#: Initial states of the paper's two scenarios, per model.
CASES: dict[str, dict[int, tuple[float, ...]]] = {
    "quad1d": {1: (-2.0, -0.5, 0.085), 2: (-10.0, -0.15, 0.0)},
}
#: Default sample period (s): the zero-order-hold period and the controllers' update period.
#: Default final time (s) per case: every controller converges within it (see the tests).
#: Plant integration tolerances (DOP853). Smaller is more faithful to the true plant.
PLANT_RTOL = 1e-10
PLANT_ATOL = 1e-12
#: Convergence test: ||x(T)||_inf <= CONVERGENCE_RATIO ||x(0)||_inf (the issue's definition).
CONVERGENCE_RATIO = 0.05


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """One closed-loop run.

    Attributes
    ----------
    t, x, u
        Sample times (N+1), states at the samples (N+1 x n, from x(0)), inputs held over each period
        (N, or N x m for m > 1 inputs).
    compute_s
        Controller time per step (N), seconds.
    u_bar
        The input bound (a float), or the m bounds (a tuple) for m > 1 inputs.
    constraint_ok
        ``|u_k| <= u_bar`` (every ``|u_jk| <= u_bar_j``) for every k (exactly, no tolerance).
    converged
        ``||x(T)||_inf <= 0.05 ||x(0)||_inf``.
    trace
        Per-step diagnostics of the controller (lists of length N), e.g. ``V``, ``r_f``, ``status``.
    settings
        The controller's settings (tunings, horizon, solver options).
    inputs
        The inputs' names for m > 1 (empty for one input).
    """

    controller: str
    dt: float
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    compute_s: np.ndarray
    u_bar: Any
    constraint_ok: bool
    converged: bool
    trace: dict[str, list[Any]] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)
    inputs: tuple[str, ...] = ()

    @property
    def m(self) -> int:
        """Number of inputs."""
        return 1 if self.u.ndim == 1 else int(self.u.shape[1])

    def _bounds(self) -> np.ndarray:
        return np.asarray(self.u_bar, dtype=float)

    @property
    def violations(self) -> int:
        """Steps at which some input exceeds its bound."""
        bad = ~(np.abs(self.u) <= self._bounds())
        return int(np.count_nonzero(bad if bad.ndim == 1 else bad.any(axis=1)))

    @property
    def max_abs_u(self) -> Any:
        """``max_k |u_k|`` (a float), or per input (a list) for m > 1."""
        if self.u.ndim == 1:
            return float(np.abs(self.u).max()) if self.u.size else 0.0
        return (np.abs(self.u).max(axis=0) if self.u.size else np.zeros(self.m)).tolist()

    @property
    def compute_ms(self) -> dict[str, float]:
        c = self.compute_s * 1e3
        if c.size == 0:
            return {"max": float("nan"), "mean": float("nan")}
        return {"max": float(c.max()), "mean": float(c.mean()), "median": float(np.median(c)),
                "first": float(c[0]), "max_after_first": float(c[1:].max()) if c.size > 1 else float("nan")}

    def to_dict(self, *, include_trace: bool = True, include_trajectories: bool = True) -> dict[str, Any]:
        """The run as a JSON-serialisable dict (the ``verify simulate --json`` object).

        The summary comes first (controller, settings, constraint check, convergence, compute
        time, peak input, ...), the per-step data last: the trajectories ``t``, ``x``, ``u`` and
        the controller's ``trace``.

        Parameters
        ----------
        include_trace : bool
            Include the per-step diagnostics (``trace``).
        include_trajectories : bool
            Include the sample times, states and inputs (``t``, ``x``, ``u``).

        Returns
        -------
        dict
            Plain lists, numbers and strings.
        """
        d: dict[str, Any] = {
            "controller": self.controller,
            "settings": self.settings,
            "constraint_ok": self.constraint_ok,
            "converged": self.converged,
            "compute_ms": self.compute_ms,
            "max_abs_u": self.max_abs_u,
            "u_bar": self.u_bar if self.u.ndim == 1 else list(self.u_bar),
        }
        if self.inputs:
            d["inputs"] = list(self.inputs)
        d.update({
            "violations": self.violations,
            "final_inf_norm": float(np.abs(self.x[-1]).max()),
            "applicable": True,
            "dt": self.dt,
            "steps": int(self.u.shape[0]),  # sample periods (rows of u, also for m > 1 inputs)
            "plant": {"integrator": "scipy DOP853", "rtol": PLANT_RTOL, "atol": PLANT_ATOL, "hold": "zero-order"},
        })
        if include_trajectories:
            d.update({"t": self.t.tolist(), "x": self.x.tolist(), "u": self.u.tolist()})
        if include_trace:
            d["trace"] = self.trace
        return d


def simulate(controller: Controller, fast: FastModel, x0: Sequence[float], *, dt: float = DEFAULT_DT,
             t_final: float, u_bar: float | Sequence[float] | None = None,
             progress: Callable[[float], None] | None = None,
             rtol: float = PLANT_RTOL, atol: float = PLANT_ATOL) -> SimulationResult:
    """Run ``controller`` in closed loop with the true plant from ``x0`` for ``t_final`` seconds.

    Parameters
    ----------
    controller
        Any :class:`~verify.control.base.Controller`; ``reset(x0)`` is called first and may raise
        :class:`~verify.control.base.NotApplicableError`.
    fast
        The compiled model (plant right-hand side).
    dt, t_final
        Sample period and final time (seconds); ``round(t_final / dt)`` steps.
    u_bar
        The input bound for ``constraint_ok`` (m > 1: the m bounds); default the model's.
    progress
        Called with the fraction done (0..1) about a hundred times.
    """
    x0 = [float(v) for v in x0]
    n = fast.n
    if len(x0) != n or not all(math.isfinite(v) for v in x0):
        raise InputError(f"x0: expected {n} finite numbers, found {x0}")
    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f"dt: expected a positive number, found {dt!r}")
    if not (math.isfinite(t_final) and t_final >= dt):
        raise InputError(f"t_final: expected a number >= dt = {dt}, found {t_final!r}")
    m = getattr(fast, "m", 1)
    if u_bar is None:
        u_bar = fast.u_bar[0] if m == 1 else fast.u_bar
    if m > 1:
        u_bar = tuple(float(b) for b in u_bar)  # type: ignore[union-attr]
        if len(u_bar) != m:
            raise InputError(f"u_bar: expected {m} bounds, found {list(u_bar)}")
    steps = round(t_final / dt)
    controller.reset(x0)
    rhs = fast.rhs
    xs = np.empty((steps + 1, n))
    xs[0] = x0
    us = np.empty(steps) if m == 1 else np.empty((steps, m))
    cs = np.empty(steps)
    trace: dict[str, list[Any]] = {}
    x = list(x0)
    every = max(1, steps // 100)
    perf = time.perf_counter
    gc_was_enabled = gc.isenabled()
    gc.collect()
    gc.disable()  # collections triggered by the integrator's garbage would land in timed steps
    try:
        _loop(controller, rhs, x, xs, us, cs, trace, steps, dt, rtol, atol, every, progress, perf, m)
    finally:
        if gc_was_enabled:
            gc.enable()
    t = np.arange(steps + 1) * dt
    constraint_ok = bool(np.all(np.abs(us) <= np.asarray(u_bar, dtype=float)))
    converged = bool(np.abs(xs[-1]).max() <= CONVERGENCE_RATIO * np.abs(xs[0]).max())
    names = tuple(input_names(fast.model)) if m > 1 else ()
    return SimulationResult(
        controller=controller.name, dt=dt, t=t, x=xs, u=us, compute_s=cs, u_bar=u_bar,
        constraint_ok=constraint_ok, converged=converged, trace=trace, settings=controller.settings(),
        inputs=names,
    )


def _loop(controller: Controller, rhs: Callable[..., list[float]], x: list[float], xs: np.ndarray,
          us: np.ndarray, cs: np.ndarray, trace: dict[str, list[Any]], steps: int, dt: float,
          rtol: float, atol: float, every: int, progress: Callable[[float], None] | None,
          perf: Callable[[], float], m: int = 1) -> None:
    from scipy.integrate import solve_ivp  # imported here: building the CLI must not load scipy

    for k in range(steps):
        t0 = perf()
        u = controller.step(x)
        t1 = perf()
        cs[k] = t1 - t0
        if m == 1:
            u = float(u)
        else:
            u = tuple(float(uj) for uj in u)
            if len(u) != m:
                raise InputError(f"{controller.name}: returned {len(u)} inputs, the model has {m}")
        us[k] = u
        for key, val in controller.diagnostics().items():
            trace.setdefault(key, []).append(val)

        def f(_t: float, y: np.ndarray, _u: Any = u) -> list[float]:
            return rhs(_u, *y.tolist())

        try:
            sol = solve_ivp(f, (0.0, dt), x, method="DOP853", rtol=rtol, atol=atol)
        except (ValueError, ZeroDivisionError, OverflowError) as exc:
            raise DomainError(f"plant: the dynamics are undefined along the trajectory after t = {k * dt:g} ({exc})") from None
        if not sol.success:
            raise DomainError(f"plant: integration failed after t = {k * dt:g}: {sol.message}")
        x = sol.y[:, -1].tolist()
        if not all(math.isfinite(v) for v in x):
            raise DomainError(f"plant: non-finite state after t = {(k + 1) * dt:g}")
        xs[k + 1] = x
        if progress is not None and (k % every == 0 or k == steps - 1):
            progress((k + 1) / steps)


# ------------------------------------------------------------------------------------------------
# one call from a model name to a result (CLI, benchmark, tests)
# ------------------------------------------------------------------------------------------------
#: Controllers by command-line name.
#: Prediction interval (s) of both MPCs: T_p = N h.


def case_state(model_name: str, case: int) -> tuple[float, ...]:
    """x(0) of a paper scenario for a shipped model."""
    cases = CASES.get(model_name)
    if cases is None or case not in cases:
        known = ", ".join(f"{m}: {sorted(c)}" for m, c in CASES.items())
        raise InputError(f"--case {case}: no such scenario for model {model_name!r} (known: {known}); give --x0")
    return cases[case]


def desired_gain(model: Any, name: str | None) -> tuple[Any, str | None]:
    """The CLF controller's desired-input gain K_d (u_d = phi_u(z, K_d z)) and its preset name.

    ``name`` given: that preset of the model's ``gains.toml`` (an unknown name is bad input). Else
    the preset named ``lqr`` if the file has one (the paper's K_lqr: Quad1D), else the file's default
    preset; a model without ``gains.toml`` uses the certificate's own K (returns ``(None, None)``).
    """
    from verify.gains import default_gain_name, list_gains, load_gain

    folder = model.folder
    if name is not None:
        if folder is None or model.gains_path is None:
            raise InputError(f"--gain {name}: the model {model.name} has no gains.toml")
        return load_gain(folder, name, model.A, model.B), name
    if folder is None or model.gains_path is None:
        return None, None
    chosen = "lqr" if "lqr" in list_gains(folder) else default_gain_name(folder)
    return load_gain(folder, chosen, model.A, model.B), chosen


def build_controller(model: Any, controller: str, x0: Sequence[float], *, dt: float = DEFAULT_DT,
                     certificate: Any = None, horizon: int | None = None,
                     step: float = DEFAULT_MPC_STEP, gain: str | None = None) -> tuple[Controller, dict[str, Any]]:
    """The named controller for ``model`` (a :class:`~verify.model.FlatModel`), ready to start at x0.

    ``gain``: the CLF controller's desired-input gain (a preset of ``gains.toml``; default
    :func:`desired_gain`); the other controllers take none (they use the certificate's K, or qMPC
    its own LQR), and giving one is bad input. ``nominal`` is the certified linearising feedback
    mu_K(x) = phi_u(z, Kz) (:mod:`.nominal`).

    ``certificate``: a path, a :class:`~verify.control.base.CertificateData` (which exists only for
    a kernel-checked certificate), or None for the shipped default
    (:func:`~verify.control.base.default_certificate_path`). A path is read with
    :meth:`CertificateData.load`: the trusted kernel runs on it before anything else. MPC horizons:
    ``horizon`` if given, else :func:`verify.control.horizon.search_for` from x0. Returns the
    controller and a record of how it was set up (certificate and kernel verdict, horizon search).

    Raises
    ------
    CertificateRejected
        The kernel rejects the certificate (exit 1 on the command line).
    InputError
        The certificate cannot be read, or was checked for another system than ``model``.
    NotApplicableError
        Missing certificate, one the kernel finds inconclusive or refuted, no feasible horizon, or
        (at ``reset``) a start outside the certified set.
    """
    from pathlib import Path

    from verify.control.base import (
        CertificateData,
        NotApplicableError,
        default_certificate_path,
    )
    from verify.control.horizon import search_for

    if controller not in CONTROLLERS:
        raise InputError(f"--controller: expected one of {', '.join(CONTROLLERS)}, found {controller!r}")
    if gain is not None and controller != "clf":
        raise InputError(f"--gain: only the clf controller takes a gain (its desired input u_d = phi_u(z, K_d z)); "
                         f"{controller} uses " + ("its own LQR gain" if controller == "qmpc" else "the certificate's K"))
    setup: dict[str, Any] = {}
    cert: CertificateData | None = None
    if controller == "qmpc" and certificate is not None:
        raise InputError("--certificate: the qmpc controller uses no certificate (its terminal set is computed "
                         "from the model's linearisation)")
    if controller in ("clf", "erg", "fmpc", "nominal"):
        if isinstance(certificate, CertificateData):
            cert = certificate
        else:
            path = Path(certificate) if certificate is not None else default_certificate_path(model.name, controller)
            if certificate is None and not path.is_file():
                gain = " --gain fmpc" if controller == "fmpc" else ""
                raise NotApplicableError(
                    f"{controller}: no certificate {path}; create it with `verify certify {model.name}{gain} --out {path}`"
                )
            cert = CertificateData.load(path)  # the kernel first: raises CertificateRejected
        cert.require_model(model)
        setup["certificate"] = cert.summary()
    if controller == "clf":
        from verify.control.clf import CLFController

        assert cert is not None
        g, gname = desired_gain(model, gain)
        if g is not None and g.n != model.n:  # pragma: no cover - load_gain validates against the model's A, B
            raise InputError(f"--gain {gname}: K has {g.n} columns, the model has n = {model.n}")
        Kd = g.K if g is not None else cert.K
        if not (gain is None and gname == "lqr"):  # the default lqr record is unchanged (Quad1D)
            setup["desired_gain"] = gname if gname is not None else "the certificate's K (no gains.toml)"
        return CLFController(model, cert, K_desired=Kd), setup
    if controller == "nominal":
        from verify.control.nominal import NominalController

        assert cert is not None
        return NominalController(model, cert), setup
    if controller == "erg":
        from verify.control.erg import ERG

        assert cert is not None
        return ERG(model, cert, dt=dt), setup
    if controller == "fmpc":
        from verify.control.fmpc import FMPC

        assert cert is not None
        cert.require_verified("FMPC (terminal set)")

        def make(N: int) -> Any:
            return FMPC(model, cert, horizon=N, step=step, dt=dt)
    else:
        from verify.control.qmpc import QMPC, terminal_ingredients

        term = terminal_ingredients(model)

        def make(N: int) -> Any:
            return QMPC(model, horizon=N, step=step, dt=dt, terminal=term)

    if horizon is None:
        hs = search_for(make, x0)
        setup["horizon_search"] = hs.to_dict()
        horizon = hs.n_used
    elif not (isinstance(horizon, int) and horizon >= 1):
        raise InputError(f"--horizon: expected a positive integer, found {horizon!r}")
    return make(horizon), setup


def run(model: Any, controller: str, *, case: int | None = None, x0: Sequence[float] | None = None,
        dt: float = DEFAULT_DT, t_final: float | None = None, certificate: Any = None,
        horizon: int | None = None, step: float = DEFAULT_MPC_STEP,
        progress: Callable[[float], None] | None = None, gain: str | None = None) -> SimulationResult:
    """Build the controller and simulate; ``model`` is a name, a folder or a FlatModel.

    Raises :class:`~verify.control.base.NotApplicableError` when the controller does not apply.
    """
    import dataclasses

    from verify.model import FlatModel, load_model

    m = model if isinstance(model, FlatModel) else load_model(str(model))
    if x0 is None:
        if case is None:
            raise InputError("give a case or x0")
        x0 = case_state(m.name, case)
    if t_final is None:
        t_final = DEFAULT_T_FINAL.get(case, max(DEFAULT_T_FINAL.values())) if case is not None else max(DEFAULT_T_FINAL.values())
    if len(x0) != m.n:
        raise InputError(f"x0: expected {m.n} finite numbers ({', '.join(m.state_names)}), found {list(x0)}")
    ctrl, setup = build_controller(m, controller, x0, dt=dt, certificate=certificate, horizon=horizon, step=step,
                                   gain=gain)
    bounds = input_bounds(m)
    res = simulate(ctrl, FastModel(m), x0, dt=dt, t_final=t_final, u_bar=bounds[0] if m.m == 1 else bounds,
                   progress=progress)
    settings = dict(res.settings)
    settings.update(setup)
    settings["t_final"] = t_final
    if case is not None:
        settings["case"] = case
    return dataclasses.replace(res, settings=settings)
