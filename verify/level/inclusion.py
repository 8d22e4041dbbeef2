r"""Second-pass counterexample search for the inclusion :math:`E(P, c) \subseteq Z_K`.

The certificate proves the inclusion with an activation tree whose data a kernel checks exactly
(:mod:`verify.level.proof`, :mod:`verify.check`). This module is a *second opinion*, independent of the
region enumeration and of the level computation: it searches for a point

.. math::
    z \in E(P, c) = \{ z : z^\top P z \le c \} \quad\text{with}\quad
    T z \notin [l, u] \quad\text{or}\quad |N(Tz)| > \beta,
    \qquad \beta = \bar u / u_{scale} - \epsilon,

where ``T`` maps ``z`` to the network inputs (``v = Kz``; coordinates the network does not take
still matter through ``v``). It answers ``'refuted'`` with such a point (re-evaluated with the
plain forward pass and the exact rational one), ``'none_found'`` when the search ends without one,
or ``'inconclusive'``. ``'none_found'`` is deliberately not ``'verified'``: the proof of the
inclusion is always the certificate's exact data checked by the kernel, never a solver's word.

Workspace exits (closed form, no MILP)
    For each input row :math:`a = \pm T_r` with bound :math:`b` (:math:`u_r` or :math:`-l_r`),

    .. math::
        \max_{z^\top P z \le c} a^\top z = \sqrt{c\, a^\top P^{-1} a}
        \quad\text{at}\quad z_a = \sqrt{c}\, \frac{P^{-1} a}{\sqrt{a^\top P^{-1} a}},

    so the ellipsoid leaves the workspace through that face iff :math:`\sqrt{c\,a^\top P^{-1}a} > b`;
    the candidate :math:`t z_a` with :math:`t = (1 + b/\sqrt{c\,a^\top P^{-1}a})/2` lies strictly inside
    the ellipsoid and strictly beyond the face.

Network violations (MILP with cutting planes)
    For each sign :math:`s = \pm 1`, the MILP

    .. math::
        \max_{z, x}\ s\, N(x) \quad\text{s.t.}\quad x = T z \in [l, u] \cap [-r, r],\quad
        \alpha_k^\top z \le \sqrt{c\, \alpha_k^\top P^{-1} \alpha_k}\,(1 + \sigma),\ k = 1..m,

    with :math:`N` in the big-M encoding of :func:`verify.encoding.bigm.add_network_block`
    (``objective_sense`` reduction, gaps 0, solved by :func:`verify.solvers.highs.solve_model`),
    :math:`r_i = \sqrt{c\, T_i P^{-1} T_i^\top}` and every constraint a supporting hyperplane of the
    ellipsoid (:math:`\sigma` = :data:`CUT_SLACK` keeps them outside it): the polyhedron is an
    outer approximation of :math:`E(P, c)`, so the MILP maximum bounds the violation over the
    ellipsoid from above. It starts from the bounding box :math:`|z_i| \le \sqrt{c (P^{-1})_{ii}}`
    and the supports in the directions :math:`\pm` (eigenvectors of :math:`P`), :math:`\pm T_r` and
    :math:`\pm T^\top w_j` (first-layer weights). Each round, at the MILP solution :math:`\bar z`
    with :math:`q = \bar z^\top P \bar z`:

    * if :math:`s N(T\bar z)` bound :math:`\le \beta` (the MIP dual bound, minus
      :data:`DOUBT_TOL`), this sign has no violation: done;
    * candidates :math:`\bar z` (if :math:`q \le c`), the boundary point
      :math:`z_b = \bar z \sqrt{c/q}` and the support point :math:`z_g` of the local gradient
      :math:`g = s T^\top \nabla N(T\bar z)` are scaled toward the origin as needed and
      re-evaluated (float forward pass, then exact rationals at the decimal point); one that
      holds is the counterexample;
    * otherwise the tangent cut at :math:`z_b`,
      :math:`\nabla(z^\top P z)|_{z_b}^\top (z - z_b) \le 0 \iff (P z_b)^\top z \le c`, which
      separates :math:`\bar z` (:math:`(P z_b)^\top \bar z = \sqrt{cq} > c`), and the support cut
      in the direction :math:`g` are added, and the MILP is solved again.

    The pre-activation bounds (big-M constants) are those of the input box above, with the first
    layer intersected with its range over the ellipsoid,
    :math:`b_j \pm \sqrt{c\, w_j^\top T P^{-1} T^\top w_j}`, padded (valid on the ellipsoid, which
    is where the encoding has to be exact; points of the polyhedron outside it only produce cuts).

A time limit, the round budget, a solver status other than optimal, a maximum violation within
:data:`DOUBT_TOL` of zero, or a workspace face touched within :data:`DOUBT_TOL` without a
counterexample that re-evaluates give ``'inconclusive'``, never ``'none_found'``.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from verify.bounds.interval import interval_bounds
from verify.bounds.lp import lp_tightened_bounds
from verify.bounds.types import NeuronBounds
from verify.errors import InputError
from verify.level.problem import LevelProblem
from verify.network import ReluNetwork
from verify.numeric.tolerances import BIGM_PAD

if TYPE_CHECKING:
    from verify.solvers.highs import SolveResult

log = logging.getLogger(__name__)

__all__ = [
    "CUT_SLACK",
    "DOUBT_TOL",
    "InclusionSearchResult",
    "reevaluate_counterexample",
    "search_inclusion_counterexample",
]

#: Relative slack on the right-hand side of every supporting hyperplane (cuts stay outside the
#: ellipsoid despite rounding). Larger is safer for the search (the polyhedron stays an outer
#: approximation); it only has to exceed the rounding of a few dot products.
CUT_SLACK = 1e-12
#: Absolute band (times 1 + beta) around zero violation in which the MILP's answer is not trusted:
#: an upper bound of the violation in (-DOUBT_TOL, 0] or an unseparable point gives 'inconclusive'.
#: Larger is safer (fewer 'none_found' on near-touching ellipsoids).
DOUBT_TOL = 1e-9
#: Factors tried, in order, to pull a candidate toward the origin until it re-evaluates inside
#: E(P, c) with its violation intact (a boundary point needs a little room for the exact check).
SCALES: tuple[float, ...] = (1.0, 1 - 1e-12, 1 - 1e-10, 1 - 1e-8, 1 - 1e-6, 1 - 1e-4)

Status = Literal["refuted", "none_found", "inconclusive"]
STATUSES: tuple[str, ...] = ("refuted", "none_found", "inconclusive")


@dataclass(frozen=True)
class InclusionSearchResult:
    """Outcome of :func:`search_inclusion_counterexample`.

    Attributes
    ----------
    status
        ``'refuted'`` (``point`` is a re-evaluated counterexample), ``'none_found'`` (the search
        ended without one: not a proof) or ``'inconclusive'`` (budget, solver status or doubt;
        see ``reason``).
    point
        The counterexample ``z`` (``None`` unless refuted).
    violation
        ``'network+'`` (:math:`N(Tz) > \\beta`), ``'network-'`` (:math:`N(Tz) < -\\beta`) or
        ``'workspace:<input>:<side>'`` (``side`` ``'upper'``/``'lower'``); ``None`` unless refuted.
    value
        :math:`z^\\top P z` of the point (``None`` unless refuted).
    level
        The level ``c`` searched (as a float).
    rounds
        MILP solves.
    cuts
        Cutting planes added during the refinement (the initial supports not counted; see
        ``stats['initial_cuts']``).
    seconds
        Wall-clock time.
    reason
        Why the search is inconclusive (``None`` otherwise).
    stats
        Details: per-sign rounds and final violation bounds, binaries, bound method, margin of
        the counterexample.
    """

    status: Status
    point: np.ndarray | None
    violation: str | None
    value: float | None
    level: float
    rounds: int
    cuts: int
    seconds: float
    reason: str | None = None
    stats: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise InputError(f"status: expected one of {STATUSES}, found {self.status!r}")
        if self.point is not None:
            p = np.array(self.point, dtype=float)
            p.setflags(write=False)
            object.__setattr__(self, "point", p)
        object.__setattr__(self, "stats", dict(self.stats))

    @property
    def refuted(self) -> bool:
        """Whether the search found a re-evaluated counterexample."""
        return self.status == "refuted"

    def to_dict(self) -> dict[str, Any]:
        """The value as JSON-ready data."""
        return {
            "status": self.status,
            "point": None if self.point is None else [repr(float(v)) for v in self.point],
            "violation": self.violation,
            "value": self.value,
            "level": self.level,
            "rounds": self.rounds,
            "cuts": self.cuts,
            "seconds": self.seconds,
            "reason": self.reason,
            "stats": dict(self.stats),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> InclusionSearchResult:
        """The inverse of :meth:`to_dict`."""
        for key in ("status", "level", "rounds", "cuts"):
            if key not in d:
                raise InputError(f"inclusion search result: missing key '{key}'")
        pt = d.get("point")
        return cls(
            status=d["status"],
            point=None if pt is None else np.array([float(Fraction(v)) if isinstance(v, str) else float(v) for v in pt]),
            violation=d.get("violation"),
            value=d.get("value"),
            level=float(d["level"]),
            rounds=int(d["rounds"]),
            cuts=int(d["cuts"]),
            seconds=float(d.get("seconds", 0.0)),
            reason=d.get("reason"),
            stats=d.get("stats", {}),
        )


# ----------------------------------------------------------------------------------------------
# Re-evaluation (float forward pass, then exact rationals at the decimal point)
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Exact:
    """The problem data as exact rationals (each float's binary value) and the level as given."""

    P: tuple[tuple[Fraction, ...], ...]
    T: tuple[tuple[Fraction, ...], ...]
    lower: tuple[Fraction, ...]
    upper: tuple[Fraction, ...]
    beta: Fraction
    c: Fraction

    @classmethod
    def of(cls, problem: LevelProblem, c: Fraction) -> _Exact:
        def mat(a: np.ndarray) -> tuple[tuple[Fraction, ...], ...]:
            return tuple(tuple(Fraction(float(v)) for v in row) for row in a)

        beta = Fraction(float(problem.u_bar)) / Fraction(float(problem.u_scale)) - Fraction(float(problem.epsilon))
        return cls(mat(problem.P), mat(problem.T), tuple(Fraction(float(v)) for v in problem.lower),
                   tuple(Fraction(float(v)) for v in problem.upper), beta, c)


def _violations_float(problem: LevelProblem, z: np.ndarray, c: float) -> dict[str, float] | None:
    """Violations at ``z`` in floating point (name -> positive margin); None if outside E(P, c)."""
    if not float(z @ problem.P @ z) <= c:
        return None
    x = problem.T @ z
    out: dict[str, float] = {}
    inside = True
    for r, name in enumerate(problem.network.inputs):
        if x[r] > problem.upper[r]:
            out[f"workspace:{name}:upper"] = float(x[r] - problem.upper[r])
            inside = False
        if x[r] < problem.lower[r]:
            out[f"workspace:{name}:lower"] = float(problem.lower[r] - x[r])
            inside = False
    if inside:  # the network constraint only applies inside the workspace
        y = float(problem.network.forward(x))
        if y > problem.bound:
            out["network+"] = y - problem.bound
        if -y > problem.bound:
            out["network-"] = -y - problem.bound
    return out


def _holds_exact(net: ReluNetwork, ex: _Exact, z: np.ndarray, kind: str) -> bool:
    """Whether ``kind`` holds at the decimal point ``repr(z)`` in exact arithmetic (and z is in E)."""
    zq = [Fraction(repr(float(v))) for v in z]
    quad = sum((ex.P[i][j] * zq[i] * zq[j] for i in range(len(zq)) for j in range(len(zq))), Fraction(0))
    if quad > ex.c:
        return False
    x = [sum((t * v for t, v in zip(row, zq)), Fraction(0)) for row in ex.T]
    if kind.startswith("workspace:"):
        _, name, side = kind.split(":")
        r = list(net.inputs).index(name)
        return x[r] > ex.upper[r] if side == "upper" else x[r] < ex.lower[r]
    if any(v > h or v < l for v, l, h in zip(x, ex.lower, ex.upper)):
        return False
    y = net.forward_exact(x)
    return y > ex.beta if kind == "network+" else -y > ex.beta


def _reevaluate(problem: LevelProblem, ex: _Exact, c: float, z: np.ndarray,
                prefer: str | None = None) -> tuple[np.ndarray, str, float] | None:
    """The first scaling ``t z`` (t in :data:`SCALES`) at which some violation holds both in floats
    and exactly; ``prefer`` is tried first. Returns (point, kind, float margin) or None."""
    for t in SCALES:
        zt = np.asarray(z, dtype=float) * t
        found = _violations_float(problem, zt, c)
        if not found:
            continue
        kinds = sorted(found, key=lambda k: (k != prefer, -found[k]))
        for kind in kinds:
            if _holds_exact(problem.network, ex, zt, kind):
                return zt, kind, found[kind]
    return None


def reevaluate_counterexample(problem: LevelProblem, c: float | str | Fraction,
                              z: Sequence[float] | np.ndarray) -> str | None:
    """The violation that ``z`` exhibits (as named in :class:`InclusionSearchResult`), or ``None``.

    ``z`` counts as a counterexample for the level ``c`` when :math:`z^\\top P z \\le c` and the
    violation holds both with the floating-point forward pass at ``z`` and in exact rational
    arithmetic at the decimal point ``repr(z_i)`` (problem data taken as their exact binary values,
    ``c`` as given: a decimal string or a Fraction is exact).
    """
    cq = _check_level(c)
    zz = np.asarray(z, dtype=float)
    if zz.shape != (problem.n,):
        raise InputError(f"z: expected {problem.n} numbers, found shape {zz.shape}")
    found = _violations_float(problem, zz, float(cq))
    if not found:
        return None
    ex = _Exact.of(problem, cq)
    for kind in sorted(found, key=lambda k: -found[k]):
        if _holds_exact(problem.network, ex, zz, kind):
            return kind
    return None


# ----------------------------------------------------------------------------------------------
# Geometry of the ellipsoid
# ----------------------------------------------------------------------------------------------
class _Ellipsoid:
    """``E(P, c)``: supports and support points through the Cholesky factor of P."""

    def __init__(self, P: np.ndarray, c: float) -> None:
        self.P, self.c = P, c
        self.L = np.linalg.cholesky(P)

    def pinv_norm2(self, a: np.ndarray) -> float:
        """:math:`a^\\top P^{-1} a`."""
        w = np.linalg.solve(self.L, a)
        return float(w @ w)

    def support(self, a: np.ndarray) -> float:
        """:math:`\\max_{z \\in E} a^\\top z = \\sqrt{c\\, a^\\top P^{-1} a}`."""
        return math.sqrt(self.c * self.pinv_norm2(a))

    def argmax(self, a: np.ndarray) -> np.ndarray:
        q = self.pinv_norm2(a)
        if q <= 0:
            return np.zeros_like(a)
        return math.sqrt(self.c / q) * np.linalg.solve(self.P, a)

    def cut(self, a: np.ndarray) -> tuple[np.ndarray, float] | None:
        """The supporting half-space ``a'z <= support(a) (1 + CUT_SLACK)``, normalised (max |a_i| = 1)."""
        s = float(np.max(np.abs(a))) if a.size else 0.0
        if not (s > 0) or not math.isfinite(s):
            return None
        a = a / s
        return a, self.support(a) * (1.0 + CUT_SLACK)


def _initial_cuts(problem: LevelProblem, ell: _Ellipsoid) -> list[tuple[np.ndarray, float]]:
    dirs = [v for v in np.linalg.eigh(problem.P)[1].T]
    dirs += [row for row in problem.T]
    dirs += [w for w in problem.network.weights[0] @ problem.T]
    cuts = []
    for d in dirs:
        for sgn in (1.0, -1.0):
            cut = ell.cut(sgn * np.asarray(d, dtype=float))
            if cut is not None:
                cuts.append(cut)
    return cuts


def _gradient(net: ReluNetwork, x: np.ndarray) -> np.ndarray:
    """Gradient of N at ``x`` on its activation region (active = pre-activation > 0)."""
    G = np.eye(net.n_inputs)
    h = x
    for W, b in zip(net.weights[:-1], net.biases[:-1]):
        pre = W @ h + b
        on = pre > 0
        G = (W @ G) * on[:, None]
        h = np.maximum(pre, 0.0)
    return (net.weights[-1] @ G)[0]


# ----------------------------------------------------------------------------------------------
# Big-M bounds over box ∩ ellipsoid
# ----------------------------------------------------------------------------------------------
def _search_bounds(problem: LevelProblem, ell: _Ellipsoid, tighten: str) -> NeuronBounds | None:
    """Neuron bounds over the workspace box cut to the ellipsoid's image (None if that box is
    empty, i.e. the ellipsoid's image misses the workspace, which cannot happen as 0 is in both)."""
    net, T = problem.network, problem.T
    r = np.array([ell.support(row) for row in T])
    r = r * (1 + 1e-9) + BIGM_PAD
    lo = np.maximum(problem.lower, -r)
    hi = np.minimum(problem.upper, r)
    if np.any(lo > hi):  # pragma: no cover - the origin is in both
        return None
    base = interval_bounds(net, lo, hi)
    lowers = [np.array(a) for a in base.lower]
    uppers = [np.array(a) for a in base.upper]
    # first layer: its exact range over the ellipsoid, padded outward
    W0, b0 = net.weights[0] @ T, net.biases[0]
    rad = np.array([ell.support(w) for w in W0])
    pad = BIGM_PAD * (1.0 + np.abs(b0) + rad)
    lowers[0] = np.maximum(lowers[0], b0 - rad - pad)
    uppers[0] = np.minimum(uppers[0], b0 + rad + pad)
    # later layers and the output by interval arithmetic from the tightened first layer
    hl, hu = np.maximum(lowers[0], 0.0), np.maximum(uppers[0], 0.0)
    out_lo, out_hi = base.output_lower, base.output_upper
    for k in range(1, len(net.weights)):
        W, b = net.weights[k], net.biases[k]
        Wp, Wn = np.maximum(W, 0.0), np.minimum(W, 0.0)
        ll, uu = Wp @ hl + Wn @ hu + b, Wp @ hu + Wn @ hl + b
        p = BIGM_PAD * (1.0 + np.abs(ll) + np.abs(uu))
        ll, uu = ll - p, uu + p
        if k == len(net.weights) - 1:
            out_lo, out_hi = max(out_lo, float(ll[0])), min(out_hi, float(uu[0]))
        else:
            lowers[k], uppers[k] = np.maximum(lowers[k], ll), np.minimum(uppers[k], uu)
            hl, hu = np.maximum(lowers[k], 0.0), np.maximum(uppers[k], 0.0)
    nb = NeuronBounds(lo, hi, tuple(lowers), tuple(uppers), out_lo, out_hi, "interval", base.stable_tol)
    if tighten == "lp":
        nb = lp_tightened_bounds(net, lo, hi, initial=nb)
    return nb


# ----------------------------------------------------------------------------------------------
# The MILP
# ----------------------------------------------------------------------------------------------
class _SignModel:
    """``max s N(Tz)`` over the network block and the current polyhedron (built once by
    :func:`verify.encoding.bigm.ellipsoid_model`, solved by :func:`verify.solvers.highs.solve_model`)."""

    def __init__(self, problem: LevelProblem, bounds: NeuronBounds, ell: _Ellipsoid, sign: int) -> None:
        from verify.encoding.bigm import ellipsoid_model  # lazy: Pyomo only when the search runs

        n = problem.n
        box = np.array([ell.support(e) for e in np.eye(n)]) * (1.0 + CUT_SLACK)
        self.model, self.block, self.z = ellipsoid_model(problem.network, bounds, problem.T, box, sign=sign)
        self.sign, self.n = sign, n
        self.n_cuts = 0

    def add_cuts(self, cuts: Sequence[tuple[np.ndarray, float]]) -> None:
        from verify.encoding.bigm import add_cuts

        add_cuts(self.model, self.z, cuts)
        self.n_cuts += len(cuts)

    def solve(self, time_limit: float | None) -> SolveResult:
        from verify.solvers.highs import solve_model

        return solve_model(self.model, point_vars=self.z, time_limit=time_limit)


# ----------------------------------------------------------------------------------------------
# The search
# ----------------------------------------------------------------------------------------------
def _check_level(c: Any) -> Fraction:
    if isinstance(c, bool):
        raise InputError(f"c: expected a positive finite number, found {c!r}")
    try:
        cq: Fraction | None = Fraction(c)
    except (TypeError, ValueError, OverflowError, ZeroDivisionError):
        cq = None
    if cq is None or cq <= 0:
        raise InputError(f"c: expected a positive finite number, found {c!r}")
    return cq


def search_inclusion_counterexample(
    problem: LevelProblem,
    c: float | str | Fraction,
    *,
    time_limit: float | None = None,
    max_rounds: int = 500,
    tighten: Literal["lp", "interval"] = "lp",
    progress: Callable[[int, int], None] | None = None,
) -> InclusionSearchResult:
    r"""Search for :math:`z \in E(P, c)` outside :math:`Z_K` (workspace exit or :math:`|N(Tz)| > \beta`).

    The method (closed form for the workspace, MILP over an outer polyhedral approximation of
    the ellipsoid refined by tangent cuts for the network) is written out in the module
    docstring. Every counterexample is re-evaluated before it is reported: :math:`z^\top P z \le c`
    and the violation hold with the floating-point forward pass ``net.forward(T @ z)`` and in exact
    rational arithmetic (``net.forward_exact``) at the decimal point ``repr(z_i)``
    (see :func:`reevaluate_counterexample`).

    ``'none_found'`` means that the MILP upper bound of :math:`s N(Tz) - \beta` over a polyhedron
    containing the ellipsoid is at most ``-DOUBT_TOL (1 + beta)`` for both signs and no workspace
    face is reached within ``DOUBT_TOL``. It is the solver's floating-point word, hence not ``'verified'``: the proof of the
    inclusion is the certificate's exact data checked by the kernel.

    Parameters
    ----------
    problem
        The level problem (network, workspace, ``K``, ``P``, ``beta``).
    c
        The level (a float, or an exact decimal string / Fraction: the exact checks use it as given).
    time_limit
        Seconds for the whole search (``None``: none). Running out gives ``'inconclusive'``
        unless a counterexample was already found.
    max_rounds
        MILP solves allowed (both signs together).
    tighten
        Big-M bounds: ``'lp'`` (:func:`verify.bounds.lp_tightened_bounds` from the
        ellipsoid-tightened interval bounds, default) or ``'interval'``.
    progress
        Called as ``progress(rounds, max_rounds)`` after each MILP.

    Returns
    -------
    InclusionSearchResult

    Raises
    ------
    InputError
        ``problem`` is not a :class:`verify.level.problem.LevelProblem`, ``c`` is not a positive finite
        number, or an option is out of range.
    """
    t0 = time.perf_counter()
    if not isinstance(problem, LevelProblem):
        raise InputError(f"problem: expected a LevelProblem, found {type(problem).__name__}")
    cq = _check_level(c)
    cf = float(cq)
    if time_limit is not None and (isinstance(time_limit, bool) or not isinstance(time_limit, (int, float))
                                   or not time_limit > 0 or math.isnan(time_limit)):
        raise InputError(f"time_limit: expected a positive number or None, found {time_limit!r}")
    if isinstance(max_rounds, bool) or not isinstance(max_rounds, int) or max_rounds < 1:
        raise InputError(f"max_rounds: expected a positive integer, found {max_rounds!r}")
    if tighten not in ("lp", "interval"):
        raise InputError(f"tighten: expected 'lp' or 'interval', found {tighten!r}")

    ex = _Exact.of(problem, cq)
    ell = _Ellipsoid(problem.P, cf)
    beta = problem.bound
    doubt = DOUBT_TOL * (1.0 + beta)
    stats: dict[str, Any] = {}
    rounds = 0
    added = 0

    def done(status: Status, hit: tuple[np.ndarray, str, float] | None = None,
             reason: str | None = None) -> InclusionSearchResult:
        point, kind, value = None, None, None
        if hit is not None:
            point, kind = hit[0], hit[1]
            value = float(point @ problem.P @ point)
            stats["margin"] = hit[2]
        res = InclusionSearchResult(status, point, kind, value, cf, rounds, added,
                                    time.perf_counter() - t0, reason, stats)
        log.info("inclusion search at c=%.10g: %s%s (%d rounds, %d cuts, %.2fs)", cf, status,
                 f" {kind}" if kind else (f" ({reason})" if reason else ""), rounds, added, res.seconds)
        return res

    # -- the origin and the workspace faces (closed form) -------------------------------------------
    hit = _reevaluate(problem, ex, cf, np.zeros(problem.n))
    if hit is not None:
        return done("refuted", hit)
    T = problem.T
    crossed = []  # (b / support: smaller = crossed deeper, face name, a, support)
    for r, name in enumerate(problem.network.inputs):
        for side, a, b in (("upper", T[r], problem.upper[r]), ("lower", -T[r], -problem.lower[r])):
            m = ell.support(a)
            if m > 0 and m > b - DOUBT_TOL * (1.0 + abs(b)):
                crossed.append((b / m, f"workspace:{name}:{side}", a, m))
    face_doubt = []
    for ratio, kind, a, m in sorted(crossed, key=lambda f: f[0]):
        hit = _reevaluate(problem, ex, cf, 0.5 * (1.0 + min(ratio, 1.0)) * ell.argmax(a), prefer=kind)
        if hit is not None:
            return done("refuted", hit)
        face_doubt.append(kind)
        log.debug("workspace face %s touched or crossed in floats, no candidate re-evaluates", kind)

    # -- the network: MILP with cutting planes --------------------------------------------------------
    bounds = _search_bounds(problem, ell, tighten)
    if bounds is None:  # pragma: no cover - defensive
        return done("inconclusive", reason="the ellipsoid's image misses the workspace")
    stats["bounds_method"] = bounds.method
    cuts = _initial_cuts(problem, ell)
    stats["initial_cuts"] = len(cuts)
    models: dict[int, _SignModel] = {}
    per_sign: dict[str, dict[str, Any]] = {}
    for sign in (1, -1):
        key = "network+" if sign > 0 else "network-"
        info: dict[str, Any] = {"rounds": 0, "violation_bound": None}
        per_sign[key] = info
        stats["signs"] = per_sign
        model = _SignModel(problem, bounds, ell, sign)
        models[sign] = model
        model.add_cuts(cuts)
        stats["binaries"] = model.block.n_binaries
        while True:
            remaining = None
            if time_limit is not None:
                remaining = time_limit - (time.perf_counter() - t0)
                if remaining <= 0:
                    return done("inconclusive", reason=f"time limit {time_limit} s reached")
            if rounds >= max_rounds:
                return done("inconclusive", reason=f"round budget {max_rounds} reached")
            if len(cuts) > model.n_cuts:
                model.add_cuts(cuts[model.n_cuts:])
            res = model.solve(remaining)
            rounds += 1
            info["rounds"] += 1
            if progress is not None:
                progress(rounds, max_rounds)
            zbar = None if res.point is None else np.asarray(res.point, dtype=float)
            if res.status != "optimal":
                if zbar is not None:
                    hit = _reevaluate(problem, ex, cf, zbar * min(1.0, math.sqrt(cf / max(float(zbar @ problem.P @ zbar), 1e-300))))
                    if hit is not None:
                        return done("refuted", hit)
                return done("inconclusive", reason=f"MILP ({key}) ended with status {res.status}")
            ub = res.bound if res.bound is not None else res.value
            if ub is None or zbar is None:
                return done("inconclusive", reason=f"MILP ({key}) optimal without a value or point")
            viol_ub = sign * ub - beta
            info["violation_bound"] = viol_ub
            if viol_ub <= -doubt:
                break  # no violation of this sign over the polyhedron, hence over the ellipsoid
            q = float(zbar @ problem.P @ zbar)
            zb = zbar * math.sqrt(cf / q) if q > cf else zbar
            g = sign * (T.T @ _gradient(problem.network, T @ zbar))
            cands = [zbar] if q <= cf else []
            cands.append(zb)
            if np.any(g != 0):
                cands.append(ell.argmax(g))
            for zc in cands:
                hit = _reevaluate(problem, ex, cf, zc, prefer=key)
                if hit is not None:
                    return done("refuted", hit)
            if viol_ub <= doubt:
                return done("inconclusive", reason=f"maximum violation ({key}) {viol_ub:.3g} within {doubt:.1g} of zero")
            if q <= cf * (1.0 + CUT_SLACK) ** 2:
                return done("inconclusive",
                            reason=f"MILP point ({key}) inside the ellipsoid does not re-evaluate as a violation")
            new = [ell.cut(problem.P @ zb)]
            if np.any(g != 0):
                new.append(ell.cut(g))
            new_cuts = [ct for ct in new if ct is not None]
            cuts.extend(new_cuts)
            added += len(new_cuts)
            log.debug("round %d (%s): violation bound %.3g, z'Pz/c = %.6g, %d cuts", rounds, key, viol_ub, q / cf, len(cuts))
    if face_doubt:
        return done("inconclusive", reason=f"the ellipsoid touches the workspace face {face_doubt[0]} "
                                           "within rounding, without a counterexample that re-evaluates")
    return done("none_found")
