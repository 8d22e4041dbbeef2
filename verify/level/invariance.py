r"""Invariance of :math:`X_K` in the original coordinates, by simulation (the paper's Fig. InvarianceTest).

Proposition 1 of the paper: if :math:`E(P, c) = \{z : z^\top P z \le c\}` lies in the admissible set,
then

.. math::  X_K = \{x : V_x(x) \le c\},\qquad V_x(x) = \phi_x^{-1}(x)^\top P\, \phi_x^{-1}(x)
           \quad\text{(eq:CLF\_original)}

is positively invariant for the true nonlinear system :math:`\dot x = f(x) + g(x) u` under

.. math::  u = \mu_K(x) = \phi_u\big(\phi_x^{-1}(x),\ K \phi_x^{-1}(x)\big)
           \quad\text{(eq:admissbleControlXU)},

with :math:`|\mu_K(x)| \le \bar u` along every trajectory and :math:`V_x(x(t)) \le V_x(x(0)) e^{-\kappa t}`.

:func:`simulate_invariance` samples initial states in :math:`X_K` (uniform in the ellipsoid in
z-coordinates, a fraction exactly on its boundary, mapped by :math:`\phi_x`), integrates the true
nonlinear closed loop with :func:`scipy.integrate.solve_ivp` (continuous-time feedback, no sampling or
saturation), and records on a dense time grid the decay ratio
:math:`\max_{t>0} V_x(x(t)) / (V_x(x(0)) e^{-\kappa t})`, the input ratio :math:`\max_t |u(t)|/\bar u`
and :math:`\max_t V_x(x(t))/c`.

This is a consistency check, not a proof. In z-coordinates the closed loop is *exactly* linear,
:math:`\dot z = (A + BK) z`, whatever the input does (no saturation is applied), so :math:`V` decays at
rate at least :math:`\kappa` by the gain's exact validation, and :math:`|u| \le \bar u` holds inside
:math:`E(P, c)` exactly when the inclusion certificate is right. What the simulation checks is that the
model's maps (:math:`\phi_x`, :math:`\phi_x^{-1}`, :math:`\phi_u`, :math:`f`, :math:`g`) are mutually
consistent and that the certified level is not contradicted on the sampled trajectories. Each
nonlinear trajectory is also compared with the closed-form linear prediction
:math:`\phi_x(e^{(A+BK)t} z_0)`; the largest deviation is reported. Trajectories not integrated
nonlinearly (``nonlinear < samples``) use that closed form directly.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.integrate
import scipy.linalg

from verify.errors import DimensionError, DomainError, IllPosedError, InputError, SolverError
from verify.numeric.arrays import readonly

if TYPE_CHECKING:  # pragma: no cover
    from verify.gains import Gain
    from verify.model import FlatModel

logger = logging.getLogger(__name__)

#: Relative slack of the simulated checks (decay ratio <= 1 + slack, V/c <= 1 + slack, |u|/u_bar <= 1 +
#: slack). It covers integration and round-off errors (about 1e-9 at rtol 1e-9), never a real
#: violation of order one. Smaller is stricter; a simulation is evidence, not proof, either way.
SIMULATION_SLACK = 1e-6
#: solve_ivp tolerances of one trajectory integrated alone (the brief: rtol 1e-9, atol 1e-12). A batch
#: of N trajectories is integrated as one system with both divided by sqrt(N): solve_ivp's RMS error
#: norm over the batch then bounds each trajectory's RMS norm by its own tolerance.
SIM_RTOL = 1e-9
SIM_ATOL = 1e-12
#: Trajectories per solve_ivp call (one vectorised system). Larger is faster and needs tighter
#: scaled tolerances.
SIM_BATCH = 500


@dataclass(frozen=True)
class InvarianceReport:
    """Worst margins over the simulated trajectories.

    Attributes
    ----------
    samples
        Number of initial states (trajectories).
    nonlinear
        How many of them were integrated with the true nonlinear dynamics (solve_ivp); the others
        follow the closed-form linear solution in z-coordinates, mapped by phi_x.
    boundary
        How many initial states lie on the boundary V_x = c.
    level
        The level c of X_K.
    kappa
        The decay rate checked.
    worst_decay_ratio
        max over trajectories and grid times t > 0 of V_x(x(t)) / (V_x(x(0)) e^{-kappa t}); <= 1 is the
        decay condition.
    worst_input_ratio
        max over trajectories and grid times of |mu_K(x(t))| / u_bar; <= 1 is admissibility.
    max_V_over_c
        max over trajectories and grid times of V_x(x(t)) / c; <= 1 is invariance.
    max_linear_deviation
        max over the nonlinear trajectories and grid times of |phi_x_inv(x(t)) - e^{(A+BK)t} z_0|_inf /
        max(1, |z_0|_inf): the consistency of the maps with the linear closed loop (about the integration
        error when the model is right).
    all_ok
        The three ratios within 1 + :data:`SIMULATION_SLACK`.
    t_final, grid_points
        Horizon and number of time-grid points per trajectory (t = 0 included).
    seeds
        The seed(s) of the sampler.
    worst_decay_state, worst_input_state, worst_V_state
        Initial states x(0) attaining the three worst values.
    seconds
        Wall-clock time.
    """

    samples: int
    nonlinear: int
    boundary: int
    level: float
    kappa: float
    worst_decay_ratio: float
    worst_input_ratio: float
    max_V_over_c: float
    max_linear_deviation: float
    all_ok: bool
    t_final: float
    grid_points: int
    seeds: tuple[int, ...]
    worst_decay_state: np.ndarray = field(repr=False)
    worst_input_state: np.ndarray = field(repr=False)
    worst_V_state: np.ndarray = field(repr=False)
    seconds: float = 0.0

    def __post_init__(self) -> None:
        for name in ("worst_decay_state", "worst_input_state", "worst_V_state"):
            object.__setattr__(self, name, readonly(getattr(self, name)))
        object.__setattr__(self, "seeds", tuple(int(s) for s in self.seeds))

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict (floats as numbers, states as lists)."""
        return {
            "samples": self.samples,
            "nonlinear": self.nonlinear,
            "boundary": self.boundary,
            "level": self.level,
            "kappa": self.kappa,
            "worst_decay_ratio": self.worst_decay_ratio,
            "worst_input_ratio": self.worst_input_ratio,
            "max_V_over_c": self.max_V_over_c,
            "max_linear_deviation": self.max_linear_deviation,
            "all_ok": self.all_ok,
            "t_final": self.t_final,
            "grid_points": self.grid_points,
            "seeds": list(self.seeds),
            "worst_decay_state": self.worst_decay_state.tolist(),
            "worst_input_state": self.worst_input_state.tolist(),
            "worst_V_state": self.worst_V_state.tolist(),
            "seconds": self.seconds,
        }


# ------------------------------------------------------------------------------------------------
# Pieces
# ------------------------------------------------------------------------------------------------
def V_x(model: FlatModel, P: np.ndarray, X: Any) -> np.ndarray:
    """V_x(x) = phi_x_inv(x)' P phi_x_inv(x) (eq:CLF_original) for rows X (N x n) -> (N,)."""
    Z = np.atleast_2d(model.phi_x_inv(np.atleast_2d(np.asarray(X, dtype=float))))
    return np.einsum("ni,ij,nj->n", Z, P, Z)


def mu_K(model: FlatModel, K: np.ndarray, X: Any) -> np.ndarray:
    """The nominal control mu_K(x) = phi_u(phi_x_inv(x), K phi_x_inv(x)) (eq:admissbleControlXU):
    rows X (N x n) -> (N,)."""
    Z = np.atleast_2d(model.phi_x_inv(np.atleast_2d(np.asarray(X, dtype=float))))
    return np.atleast_1d(model.phi_u(Z, Z @ K))


def sample_ellipsoid(P: np.ndarray, level: float, count: int, *, boundary_fraction: float,
                     rng: np.random.Generator) -> tuple[np.ndarray, int]:
    """``count`` points of E(P, level) in z-coordinates: uniform in the ellipsoid, the first
    ``round(boundary_fraction * count)`` on its boundary (uniform in direction on the P-sphere).

    Returns
    -------
    (Z, boundary)
        The points (count x n) and how many lie on the boundary.
    """
    n = P.shape[0]
    L = np.linalg.cholesky(P)  # P = L L'; z = L^{-T} s gives z'Pz = |s|^2
    S = rng.normal(size=(count, n))
    S /= np.linalg.norm(S, axis=1)[:, None]
    nb = round(boundary_fraction * count)
    r = rng.uniform(size=count) ** (1.0 / n)
    r[:nb] = 1.0
    S *= (math.sqrt(level) * r)[:, None]
    Z = scipy.linalg.solve_triangular(L, S.T, trans="T", lower=True).T
    return Z, nb


def _integrate_batch(model: FlatModel, K: np.ndarray, X0: np.ndarray, t_eval: np.ndarray,
                     rtol: float, atol: float) -> np.ndarray:
    """Nonlinear closed loop for the rows of X0 as one vectorised system: (N x n) -> (T x N x n)."""
    N, n = X0.shape
    scale = math.sqrt(N)

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        X = y.reshape(N, n)
        u = mu_K(model, K, X)
        return (model.f(X) + model.g(X) * u[:, None]).reshape(-1)

    try:
        sol = scipy.integrate.solve_ivp(rhs, (0.0, float(t_eval[-1])), X0.reshape(-1), method="DOP853",
                                        t_eval=t_eval, rtol=rtol / scale, atol=atol / scale)
    except DomainError as exc:
        raise DomainError(f"invariance: phi_u undefined along a simulated trajectory (the level is not admissible): {exc}") from None
    if sol.status != 0 or sol.y.shape[1] != len(t_eval):
        raise SolverError(f"invariance: solve_ivp failed: {sol.message}")
    return sol.y.T.reshape(len(t_eval), N, n)


# ------------------------------------------------------------------------------------------------
def simulate_invariance(
    model: FlatModel,
    gain: Gain,
    level: float,
    *,
    samples: int = 1000,
    boundary_fraction: float = 0.5,
    t_final: float = 10.0,
    grid_points: int = 1001,
    nonlinear: int | None = None,
    seed: int | Sequence[int] = 0,
    rtol: float = SIM_RTOL,
    atol: float = SIM_ATOL,
    batch: int = SIM_BATCH,
    slack: float = SIMULATION_SLACK,
) -> InvarianceReport:
    r"""Simulate the nonlinear closed loop from states sampled in X_K and report the worst margins.

    A consistency check of the maps and of the certificate, not a proof (see the module docstring):
    in z-coordinates the loop is exactly :math:`\dot z = (A+BK)z`.

    Parameters
    ----------
    model
        The flat model (:func:`verify.model.load_model`).
    gain
        Gain with ``K``, ``P``, ``kappa`` (:func:`verify.gains.load_gain`).
    level
        The level c of X_K = {x : V_x(x) <= c}.
    samples
        Number of initial states (>= 1).
    boundary_fraction
        Fraction of them placed on the boundary V_x = c (in [0, 1]).
    t_final
        Horizon in seconds (> 0).
    grid_points
        Time-grid points per trajectory, t = 0 and t_final included (>= 2).
    nonlinear
        How many trajectories (the first ones, boundary points first) are integrated with the true
        nonlinear dynamics; the others use the closed form. None: all of them.
    seed
        Seed (or sequence of seeds) of :func:`numpy.random.default_rng`.
    rtol, atol
        solve_ivp tolerances of one trajectory (scaled down for batches, see :data:`SIM_RTOL`).
    batch
        Trajectories per solve_ivp call.
    slack
        Relative slack of the pass/fail decisions (:data:`SIMULATION_SLACK`).

    Returns
    -------
    InvarianceReport

    Raises
    ------
    InputError
        Invalid options.
    DomainError
        phi_u (or phi_x) undefined at a sampled state or along a trajectory.
    SolverError
        solve_ivp failed.
    """
    t0 = time.perf_counter()
    if not (isinstance(samples, int) and samples >= 1):
        raise InputError(f"samples: expected an integer >= 1, found {samples!r}")
    if not 0.0 <= boundary_fraction <= 1.0:
        raise InputError(f"boundary_fraction: expected a number in [0, 1], found {boundary_fraction!r}")
    if not (math.isfinite(t_final) and t_final > 0):
        raise InputError(f"t_final: expected a positive number, found {t_final!r}")
    if not (isinstance(grid_points, int) and grid_points >= 2):
        raise InputError(f"grid_points: expected an integer >= 2, found {grid_points!r}")
    if not (math.isfinite(level) and level > 0):
        raise InputError(f"level: expected a positive number, found {level!r}")
    if nonlinear is None:
        nonlinear = samples
    if not (isinstance(nonlinear, int) and 0 <= nonlinear <= samples):
        raise InputError(f"nonlinear: expected an integer in [0, {samples}], found {nonlinear!r}")
    if not (isinstance(batch, int) and batch >= 1):
        raise InputError(f"batch: expected an integer >= 1, found {batch!r}")
    P, K, kappa = np.asarray(gain.P, dtype=float), np.asarray(gain.K, dtype=float), float(gain.kappa)
    n = model.n
    if P.shape != (n, n) or K.shape != (n,):
        raise DimensionError(f"gain: expected P {n}x{n} and K of length {n} for model {model.name}, found {P.shape}, {K.shape}")
    try:
        np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        raise IllPosedError("gain.P: not positive definite") from None

    seeds = (seed,) if isinstance(seed, int) else tuple(seed)
    rng = np.random.default_rng(list(seeds) if len(seeds) > 1 else seeds[0])
    Z0, nb = sample_ellipsoid(P, level, samples, boundary_fraction=boundary_fraction, rng=rng)
    try:
        X0 = np.atleast_2d(model.phi_x(Z0))
    except DomainError as exc:
        raise DomainError(f"invariance: phi_x undefined at a sampled point of E(P, {level}): {exc}") from None

    t_eval = np.linspace(0.0, t_final, grid_points)
    Acl = model.A + model.B @ K[None, :]
    # Closed-form linear solution z(t) = e^{Acl t} z0 on the (uniform) grid, every trajectory:
    # (T x N x n), propagated by the one-step matrix (round-off grows like T * 1e-16).
    step = scipy.linalg.expm(Acl * (t_eval[1] - t_eval[0]))
    Zlin = np.empty((grid_points, samples, n))
    Zlin[0] = Z0
    for k in range(1, grid_points):
        Zlin[k] = Zlin[k - 1] @ step.T

    decay = np.empty(samples)
    uin = np.empty(samples)
    vmax = np.empty(samples)
    dev = 0.0
    ubar = model.u_bar
    expk = np.exp(-kappa * t_eval)

    def record(idx: np.ndarray, Zt: np.ndarray) -> None:
        """Zt: flat coordinates along the trajectories idx (T x m x n); u from them."""
        T, m, _ = Zt.shape
        flat = Zt.reshape(T * m, n)
        V = np.einsum("ni,ij,nj->n", flat, P, flat).reshape(T, m)
        try:
            U = np.atleast_1d(model.phi_u(flat, flat @ K)).reshape(T, m)
        except DomainError as exc:
            raise DomainError(f"invariance: phi_u undefined along a simulated trajectory (the level is not admissible): {exc}") from None
        V0 = V[0]
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = V[1:] / (V0[None, :] * expk[1:, None])
        ratio = np.where(V0[None, :] > 0, ratio, 0.0)
        decay[idx] = ratio.max(axis=0)
        uin[idx] = np.abs(U).max(axis=0) / ubar
        vmax[idx] = V.max(axis=0) / level

    for start in range(0, nonlinear, batch):
        idx = np.arange(start, min(start + batch, nonlinear))
        Xt = _integrate_batch(model, K, X0[idx], t_eval, rtol, atol)
        T, m, _ = Xt.shape
        Zt = np.asarray(model.phi_x_inv(Xt.reshape(T * m, n))).reshape(T, m, n)
        scale = np.maximum(1.0, np.abs(Z0[idx]).max(axis=1))
        dev = max(dev, float((np.abs(Zt - Zlin[:, idx]).max(axis=(0, 2)) / scale).max()))
        record(idx, Zt)
        logger.debug("invariance: %d/%d nonlinear trajectories integrated", idx[-1] + 1, nonlinear)
    if nonlinear < samples:
        idx = np.arange(nonlinear, samples)
        Xt = np.asarray(model.phi_x(Zlin[:, idx].reshape(-1, n))).reshape(len(t_eval), len(idx), n)
        record(idx, np.asarray(model.phi_x_inv(Xt.reshape(-1, n))).reshape(len(t_eval), len(idx), n))

    kd, ku, kv = int(np.argmax(decay)), int(np.argmax(uin)), int(np.argmax(vmax))
    ok = bool(decay[kd] <= 1 + slack and uin[ku] <= 1 + slack and vmax[kv] <= 1 + slack)
    rep = InvarianceReport(
        samples=samples, nonlinear=nonlinear, boundary=nb, level=float(level), kappa=kappa,
        worst_decay_ratio=float(decay[kd]), worst_input_ratio=float(uin[ku]), max_V_over_c=float(vmax[kv]),
        max_linear_deviation=dev, all_ok=ok, t_final=float(t_final), grid_points=grid_points, seeds=seeds,
        worst_decay_state=X0[kd], worst_input_state=X0[ku], worst_V_state=X0[kv],
        seconds=time.perf_counter() - t0,
    )
    logger.info("invariance at level %.6g: decay %.6f, input %.6f, V/c %.6f, deviation %.2e (%s, %.1f s)",
                level, rep.worst_decay_ratio, rep.worst_input_ratio, rep.max_V_over_c, dev,
                "ok" if ok else "VIOLATED", rep.seconds)
    return rep
