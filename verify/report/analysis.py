"""The computations behind a report, run once and kept as plain data for the figures and the page.

Each step is independent: a step that cannot run (no gain in an audit, no system in an abstract
problem, phi_u undefined along a simulated trajectory...) records why in :attr:`Analysis.skipped`
instead of failing the whole report. None of these numbers is a proof: the proof is the
certificate, re-checked by the kernel (:func:`kernel_verdict`).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from verify.errors import VerifyError
from verify.report.data import Subject

if TYPE_CHECKING:  # pragma: no cover
    from verify.audit import NetworkFacts
    from verify.direct import RayCastResult
    from verify.level.invariance import InvarianceReport
    from verify.regions import BoundaryFacet, Polytope, Region

logger = logging.getLogger(__name__)

#: Decay rates of the PI-set comparison (the paper's Fig. AirCraftMultigains uses LMI gains for
#: several kappa); the certificate's own kappa is added.
MULTIGAIN_KAPPAS = (0.01, 0.1, 0.5, 1.0)
#: Trajectories drawn in the invariance figure (from the boundary of X_K) and their horizon
#: factor: t_final = factor / |slowest closed-loop eigenvalue|, clipped to [5, 60] s.
TRAJECTORIES = 12
HORIZON_FACTOR = 5.0
#: Initial states of the invariance summary (simulate_invariance): all integrated nonlinearly.
INVARIANCE_SAMPLES = 200


@dataclass(frozen=True)
class Trajectories:
    """Closed-loop trajectories of the true nonlinear system under mu_K (original coordinates)."""

    t: np.ndarray            # (T,)
    x: np.ndarray            # (T, N, n)
    u: np.ndarray            # (T, N)
    V: np.ndarray            # (T, N): V_x(x(t))
    kappa: float
    level: float


@dataclass(frozen=True)
class GainLevel:
    """One gain of the PI-set comparison: its level by per-region QPs (floating point, not certified)."""

    label: str
    kappa: float
    K: np.ndarray
    P: np.ndarray
    level: float | None
    volume: float | None
    certified: bool
    note: str = ""


@dataclass
class Analysis:
    """Results of the report's computations (any may be None; :attr:`skipped` says why)."""

    facts: NetworkFacts | None = None
    regions: list[Region] | None = None
    vtilde: list[Polytope] | None = None
    zk: list[Polytope] | None = None
    boundary: list[BoundaryFacet] | None = None
    ray: RayCastResult | None = None
    invariance: InvarianceReport | None = None
    trajectories: Trajectories | None = None
    multigains: list[GainLevel] | None = None
    kernel: dict[str, Any] | None = None
    simulations: dict[str, Any] | None = None
    skipped: dict[str, str] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)


def _step(an: Analysis, name: str, fn: Callable[[], Any]) -> Any:
    t = time.perf_counter()
    try:
        return fn()
    except (VerifyError, np.linalg.LinAlgError, ValueError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        an.skipped[name] = msg
        logger.info("report: %s skipped: %s", name, msg)
        return None
    finally:
        an.timings[name] = time.perf_counter() - t


def report_verdict(verdict: Mapping[str, Any], seconds: float = 0.0) -> dict[str, Any]:
    """The kernel's summary as the report shows it: ``{"valid", "status", "checked", ..., "seconds"}``
    (``valid``: a verified claim or a verified refutation; an inconclusive certificate claims nothing)."""
    res = dict(verdict)
    res["valid"] = res.get("status") in ("verified", "refuted") and bool(res.get("checked"))
    res.setdefault("seconds", seconds)
    return res


def kernel_verdict(text: str, where: str = "certificate") -> dict[str, Any]:
    """Run the trusted kernel on the exact certificate text (see :func:`report_verdict`).

    Raises :class:`~verify.errors.CertificateRejected` when a link fails (exit 1) and
    :class:`~verify.errors.InputError` when the text cannot be read as a certificate (exit 2): no
    report is ever written for a certificate the kernel rejects."""
    from verify.certify.certificate import check_text

    t0 = time.perf_counter()
    res = check_text(text, where)
    return report_verdict(res, time.perf_counter() - t0)


def trajectories(subject: Subject, *, count: int = TRAJECTORIES, seed: int = 0, points: int = 401) -> Trajectories:
    """Integrate the nonlinear closed loop from ``count`` states on the boundary of X_K."""
    import scipy.integrate

    from verify.errors import SolverError
    from verify.level.invariance import V_x, mu_K, sample_ellipsoid

    model, gain, level = subject.model, subject.gain, subject.level
    assert model is not None and gain is not None and level is not None
    P, K = np.asarray(gain.P), np.asarray(gain.K)
    n = model.n
    rng = np.random.default_rng(seed)
    Z0, _ = sample_ellipsoid(P, level, count, boundary_fraction=1.0, rng=rng)
    X0 = np.atleast_2d(model.phi_x(Z0))
    eig = np.linalg.eigvals(model.A + model.B @ K[None, :])
    slow = float(np.min(np.abs(eig.real))) if eig.size else 1.0
    t_final = float(np.clip(HORIZON_FACTOR / max(slow, 1e-9), 5.0, 60.0))
    t_eval = np.linspace(0.0, t_final, points)

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        X = y.reshape(count, n)
        u = mu_K(model, K, X)
        return (model.f(X) + model.g(X) * u[:, None]).reshape(-1)

    sol = scipy.integrate.solve_ivp(rhs, (0.0, t_final), X0.reshape(-1), method="DOP853", t_eval=t_eval,
                                    rtol=1e-9, atol=1e-12)
    if sol.status != 0 or sol.y.shape[1] != len(t_eval):
        raise SolverError(f"trajectories: solve_ivp failed: {sol.message}")
    X = sol.y.T.reshape(len(t_eval), count, n)
    flat = X.reshape(-1, n)
    U = mu_K(model, K, flat).reshape(len(t_eval), count)
    V = V_x(model, P, flat).reshape(len(t_eval), count)
    return Trajectories(t=t_eval, x=X, u=U, V=V, kappa=float(gain.kappa), level=float(level))


def multigains(subject: Subject, kappas: Sequence[float] = MULTIGAIN_KAPPAS) -> list[GainLevel]:
    """PI sets of LMI gains for several kappa (eq:LMIGainPara, max log det), each with its level by
    per-region QPs for the certificate's network and epsilon, plus the certificate's own gain."""
    from verify.gains import lmi_gain
    from verify.level import LevelProblem, level_qp
    from verify.report.geometry import ellipsoid_volume

    gain, net = subject.gain, subject.network
    assert gain is not None and subject.epsilon is not None and net is not None
    n = gain.n
    A = np.array([[1.0 if j == i + 1 else 0.0 for j in range(n)] for i in range(n)])
    B = np.array([[1.0 if i == n - 1 else 0.0] for i in range(n)])
    out = []
    if subject.level is not None:
        out.append(GainLevel(label=f"{gain.name} (certificate)", kappa=float(gain.kappa), K=np.asarray(gain.K),
                             P=np.asarray(gain.P), level=subject.level,
                             volume=ellipsoid_volume(gain.P, subject.level) if subject.level > 0 else 0.0,
                             certified=subject.status == "verified"))
    for kappa in sorted({float(k) for k in kappas}):
        g = lmi_gain(A, B, repr(kappa))
        try:
            prob = LevelProblem(network=net, lower=subject.lower, upper=subject.upper, A=A, B=B, K=g.K,
                                P=g.P, kappa=g.kappa, epsilon=subject.epsilon, u_bar=subject.u_bar,
                                u_scale=subject.u_scale, model=subject.model_name)
            lev = level_qp(prob).level
            vol = ellipsoid_volume(g.P, lev)
            note = ""
        except VerifyError as exc:
            lev, vol, note = None, None, str(exc).splitlines()[0]
        out.append(GainLevel(label=f"LMI kappa = {kappa:g}", kappa=kappa, K=np.asarray(g.K), P=np.asarray(g.P),
                             level=lev, volume=vol, certified=False, note=note))
    return out


def load_simulations(path: Path) -> dict[str, Any]:
    """Read an optional simulations file: a list of ``verify simulate --json`` outputs (each with
    ``controller`` and ``case``), ``{"runs": [...]}``, or ``{"clf/1": {...}, ...}``. Returns
    ``{"runs": [...], "source": path}`` with each run's controller and case filled in."""
    from verify.errors import InputError
    from verify.files.jsonio import read_json

    data = read_json(path, what="simulations file")
    runs: list[dict[str, Any]] = []
    if isinstance(data, Mapping) and isinstance(data.get("runs"), list):
        items: list[Any] = list(data["runs"])
    elif isinstance(data, list):
        items = list(data)
    elif isinstance(data, Mapping):
        items = []
        for key, val in data.items():
            if isinstance(val, Mapping):
                v = dict(val)
                if "/" in str(key):
                    c, k = str(key).split("/", 1)
                    v.setdefault("controller", c)
                    v.setdefault("case", k)
                items.append(v)
    else:
        items = []
    for i, r in enumerate(items):
        if not isinstance(r, Mapping) or "controller" not in r:
            raise InputError(f"{path}: run {i}: expected an object with 'controller' (and 'case')")
        runs.append(dict(r))
    if not runs:
        raise InputError(f"{path}: no simulation runs found")
    return {"runs": runs, "source": str(path)}


def analyse(subject: Subject, *, kernel: Mapping[str, Any] | None = None,
            simulations: Path | None = None, invariance_samples: int = INVARIANCE_SAMPLES,
            ray: RayCastResult | None = None) -> Analysis:
    """Run every computation the report needs (see the module docstring). ``kernel``: the kernel's
    verdict on the certificate (:func:`report_verdict`; the kernel is run by the caller, before any
    computation: see :func:`verify.report.render.write_report`), None for an audit without a
    certificate. ``ray``: a ray cast already computed for this model and gain (an audit's), reused
    instead of recomputed."""
    from verify.audit import network_facts
    from verify.direct import ray_cast_limit
    from verify.level.invariance import simulate_invariance
    from verify.regions import (
        boundary_facets,
        enumerate_regions,
        flat_to_input_map,
        tightened_union,
        zk_union,
    )

    an = Analysis()
    net, lo, hi = subject.network, subject.lower, subject.upper
    if kernel is not None:
        an.kernel = dict(kernel)
    else:
        an.skipped["kernel"] = "no certificate (an audit without a gain)"
    bound = subject.bound
    gain = subject.gain
    if net is None:
        why = "direct certificate: no network (the exact constraint is proven on phi_u itself)"
        for step in ("regions", "zk", "multigains"):
            an.skipped[step] = why
    else:
        an.regions = _step(an, "regions", lambda: enumerate_regions(net, lo, hi))
        if an.regions is not None:
            regs = an.regions
            an.facts = _step(an, "facts", lambda: network_facts(net, lo, hi, regions=regs))
        if bound is not None and bound > 0 and an.regions is not None:
            regs = an.regions
            an.vtilde = _step(an, "vtilde", lambda: tightened_union(regs, bound))
        if gain is not None and bound is not None and bound > 0:
            T = flat_to_input_map(net.inputs, gain.K)
            an.zk = _step(an, "zk", lambda: zk_union(net, lo, hi, T, bound))
            if an.zk is not None:
                pieces = an.zk
                an.boundary = _step(an, "boundary", lambda: boundary_facets(pieces))
            an.multigains = _step(an, "multigains", lambda: multigains(subject))
        else:
            an.skipped["zk"] = "no gain" if gain is None else "no tightened set (epsilon >= u_bar/u_scale)"
    model = subject.model
    if model is not None and gain is not None:
        an.ray = ray if ray is not None else _step(an, "ray", lambda: ray_cast_limit(model, gain))
        level = subject.level
        if level is not None and level > 0:
            an.invariance = _step(an, "invariance", lambda: simulate_invariance(
                model, gain, level, samples=invariance_samples, nonlinear=invariance_samples, t_final=10.0))
            an.trajectories = _step(an, "trajectories", lambda: trajectories(subject))
        else:
            an.skipped["invariance"] = "no positive level"
    elif model is None:
        an.skipped["ray"] = "no system definition (abstract problem): phi_u is unknown"
    if simulations is not None:
        sims = simulations
        an.simulations = _step(an, "simulations", lambda: load_simulations(sims))
    return an


def tightness(subject: Subject, an: Analysis) -> float | None:
    """level / ray-cast limit of the exact constraint (a lower estimate of the true ratio)."""
    if an.ray is None or subject.level is None or not math.isfinite(an.ray.limit) or an.ray.limit <= 0:
        return None
    return subject.level / an.ray.limit
