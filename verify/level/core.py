r"""The invariant level: the largest ``c`` with ``E(P, c) = {z : z'Pz <= c}`` inside

.. math::  S = \{ z : T z \in Z_w,\ |N(Tz)| \le \beta \},\qquad \beta = \bar u / u_{scale} - \epsilon,

where ``T`` maps ``z`` to the network inputs (row ``e_i`` for an input ``z_i``, row ``K`` for ``v``).
The largest such ``c`` is the minimum of ``z'Pz`` over the closure of the complement of ``S``:

* the workspace exit faces ``{(Tz)_i >= u_i}`` and ``{(Tz)_i <= l_i}``, each in closed form
  ``b^2 / (a'P^{-1}a)`` at ``z = b P^{-1} a / (a'P^{-1} a)``;
* the violating part of every activation region ``R = {x : Gx <= h}`` of the network on the box, on
  which ``N(x) = c'x + c_0``: ``{z : G T z <= h,\ \pm(c'Tz + c_0) >= \beta}``.

Two independent methods compute the network part:

``qp``
    the paper's eq:manyQPs over regions: one convex QP per candidate piece (highspy), pieces
    sorted by the closed-form bound of their half-space alone, and skipped once that bound reaches
    the incumbent (a half-space contains the piece, so its minimum is a lower bound);
``miqp``
    eq:InvarianceMIQP over the big-M encoding of the network, with no use of the region
    enumeration: best-first branch and bound over the activation binaries with convex QP
    relaxations solved by HiGHS (HiGHS has no MIQP). Pre-activation bounds are intersected with
    the ellipsoid of the incumbent level (no optimum lies outside it), which fixes many neurons.

Both return the level, the witness ``z*`` (re-evaluated with the forward pass) and the active
piece. These are floating-point optima; the certificate (issue 4) carries what makes them proofs.
"""

from __future__ import annotations

import heapq
import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from verify.errors import DimensionError, IllPosedError, InputError, SolverError, VerifyError, check_shape
from verify.network import ReluNetwork
from verify.numeric.tolerances import BIGM_PAD

log = logging.getLogger(__name__)

#: Relative tolerance below which a lower bound counts as reaching the incumbent (pruning).
#: Smaller is more exact; the methods agree to about 1e-10 relative with this value.
PRUNE_RTOL = 1e-12
#: A relaxed binary within this of 0 or 1 counts as integral (then the leaf is re-solved with the
#: binaries fixed, so the value reported is that of a point of the exact encoding).
INTEGRAL_TOL = 1e-9
#: A witness re-evaluated with the forward pass may miss the bound by this much (absolute, in
#: network output units) before the result is flagged as numerically doubtful.
WITNESS_TOL = 1e-7


def input_map(inputs: Sequence[str], K: np.ndarray, n: int) -> np.ndarray:
    """The matrix ``T`` with ``network input = T z`` under ``v = K z``."""
    T = np.zeros((len(inputs), n))
    for r, name in enumerate(inputs):
        if name == "v":
            T[r] = K
        else:
            i = int(name[1:]) - 1
            if not 0 <= i < n:
                raise InputError(f"network.inputs: '{name}' is not a coordinate of z1..z{n}")
            T[r, i] = 1.0
    return T


@dataclass(frozen=True)
class LevelProblem:
    """A level problem (contracts section 4): network, workspace, dynamics, gain and epsilon."""

    network: ReluNetwork
    lower: np.ndarray
    upper: np.ndarray
    A: np.ndarray
    B: np.ndarray
    K: np.ndarray
    P: np.ndarray
    kappa: float
    epsilon: float
    u_bar: float
    u_scale: float = 1.0
    model: str | None = None

    def __post_init__(self) -> None:
        for name in ("lower", "upper", "A", "B", "K", "P"):
            a = np.array(getattr(self, name), dtype=float)
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        self.validate()

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def bound(self) -> float:
        """The tightened bound beta = u_bar/u_scale - epsilon (network output units)."""
        return self.u_bar / self.u_scale - self.epsilon

    @property
    def T(self) -> np.ndarray:
        return input_map(self.network.inputs, self.K, self.n)

    def validate(self) -> None:
        n = self.A.shape[0] if self.A.ndim == 2 else -1
        check_shape("A", self.A.shape, (n, n))
        check_shape("B", self.B.shape, (n, 1))
        check_shape("K", self.K.shape, (n,))
        check_shape("P", self.P.shape, (n, n))
        d = self.network.n_inputs
        check_shape("workspace.lower", self.lower.shape, (d,))
        check_shape("workspace.upper", self.upper.shape, (d,))
        for name in ("A", "B", "K", "P", "lower", "upper"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise InputError(f"{name}: contains NaN or inf")
        for x, name in ((self.kappa, "kappa"), (self.epsilon, "epsilon"), (self.u_bar, "u_bar"), (self.u_scale, "u_scale")):
            if not math.isfinite(x):
                raise InputError(f"{name}: expected a finite number, found {x}")
        input_map(self.network.inputs, self.K, n)  # names consistent with n
        if not np.array_equal(self.P, self.P.T):
            raise IllPosedError("P: not symmetric")
        try:
            np.linalg.cholesky(self.P)
        except np.linalg.LinAlgError:
            raise IllPosedError("P: not positive definite") from None
        if np.any(self.lower > self.upper):
            raise IllPosedError("workspace.lower: exceeds workspace.upper")
        if np.any(self.lower > 0) or np.any(self.upper < 0):
            raise IllPosedError(f"workspace: does not contain the origin (lower {self.lower.tolist()}, upper {self.upper.tolist()})")
        if self.u_bar <= 0 or self.u_scale <= 0:
            raise IllPosedError("u_bar, u_scale: must be positive")
        if self.epsilon < 0:
            raise IllPosedError(f"epsilon: must be non-negative, found {self.epsilon}")
        if self.bound <= 0:
            raise IllPosedError(
                f"epsilon: {self.epsilon} >= u_bar/u_scale = {self.u_bar / self.u_scale}: the tightened set is empty"
            )

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], *, source: str = "problem") -> "LevelProblem":
        """Read a problem (contracts section 4); every error names ``source`` and the field.

        Numbers are JSON numbers, decimal strings or ``"p/q"`` ratios (within the limits of
        :mod:`verify.numeric.limits`), read as the nearest doubles.
        """
        if not isinstance(d, Mapping):
            raise InputError(f"{source}: expected a JSON object, found {_kind(d)}")
        required = ("network", "workspace", "u_bar", "epsilon", "A", "B", "K", "P", "kappa")
        for key in required:
            if key not in d:
                raise InputError(f"{source}: missing key '{key}'")
        net = ReluNetwork.from_dict(d["network"], source=f"{source}: network")
        ws = d["workspace"]
        if not isinstance(ws, Mapping) or "lower" not in ws or "upper" not in ws:
            raise InputError(f"{source}: workspace: expected an object with 'lower' and 'upper', found {_kind(ws)}")

        def arr(value: Any, where: str, ndim: int) -> np.ndarray:
            return _array(value, f"{source}: {where}", ndim)

        def scalar(key: str, default: Any = None) -> float:
            value = d.get(key, default)
            if isinstance(value, (list, tuple, Mapping)):
                raise InputError(f"{source}: {key}: expected a number, found {_kind(value)}")
            return float(arr(value, key, 0))

        parts = dict(
            network=net,
            lower=arr(ws["lower"], "workspace.lower", 1),
            upper=arr(ws["upper"], "workspace.upper", 1),
            A=arr(d["A"], "A", 2),
            B=arr(d["B"], "B", 2),
            K=arr(d["K"], "K", 1),
            P=arr(d["P"], "P", 2),
            kappa=scalar("kappa"),
            epsilon=scalar("epsilon"),
            u_bar=scalar("u_bar"),
            u_scale=scalar("u_scale", 1),
            model=d.get("model") if isinstance(d.get("model"), str) else None,
        )
        try:
            return cls(**parts)  # type: ignore[arg-type]
        except VerifyError as exc:  # shapes, definiteness...: the same message, naming the file
            raise type(exc)(f"{source}: {exc}") from None

    def to_dict(self) -> dict[str, Any]:
        return {
            "model": self.model,
            "network": self.network.to_dict(),
            "workspace": {"lower": self.lower.tolist(), "upper": self.upper.tolist()},
            "u_bar": self.u_bar,
            "u_scale": self.u_scale,
            "epsilon": self.epsilon,
            "A": self.A.tolist(),
            "B": self.B.tolist(),
            "K": self.K.tolist(),
            "P": self.P.tolist(),
            "kappa": self.kappa,
        }


def _kind(value: Any) -> str:
    """How a JSON value is described in messages: ``a list``, ``an object``, ``the string '1e9'``."""
    if isinstance(value, (list, tuple)):
        return "a list"
    if isinstance(value, Mapping):
        return "an object"
    if isinstance(value, str):
        return f"the string {value[:40]!r}"
    return type(value).__name__


def _number(value: Any, where: str) -> float:
    """One finite double from a JSON number, a decimal string or a ``"p/q"`` ratio."""
    from fractions import Fraction

    from verify.numeric.limits import check_number_text

    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise InputError(f"{where}: expected a number, found {_kind(value)}")
    if isinstance(value, str):
        check_number_text(value, where)
        try:
            x = float(Fraction(value.strip()))
        except (ValueError, ZeroDivisionError):
            raise InputError(f"{where}: expected a number, decimal string or 'p/q', found {_kind(value)}") from None
        except OverflowError:
            raise InputError(f"{where}: {value!r} overflows a double (expected a finite number)") from None
    else:
        try:
            x = float(value)
        except OverflowError:
            raise InputError(f"{where}: integer overflows a double (expected a finite number)") from None
    if not math.isfinite(x):
        raise InputError(f"{where}: expected a finite number, found {x}")
    return x


def _array(value: Any, where: str, ndim: int) -> np.ndarray:
    """A float array of exactly ``ndim`` dimensions (0: a scalar, 1: a list of numbers, 2: a list
    of rows of equal length) from JSON values; the message names ``where`` and what was found."""
    want = ("a number", "a list of numbers", "a matrix (a list of rows of numbers)")[ndim]
    if ndim == 0:
        return np.array(_number(value, where))
    if not isinstance(value, (list, tuple)):
        raise InputError(f"{where}: expected {want}, found {_kind(value)}")
    if ndim == 1:
        bad = next((i for i, v in enumerate(value) if isinstance(v, (list, tuple, Mapping))), None)
        if bad is not None:
            raise InputError(f"{where}[{bad}]: expected a number, found {_kind(value[bad])}")
        return np.array([_number(v, f"{where}[{i}]") for i, v in enumerate(value)], dtype=float)
    rows = [_array(r, f"{where}[{i}]", 1) for i, r in enumerate(value)]
    if len({r.size for r in rows}) > 1:
        raise DimensionError(f"{where}: rows of unequal length {[r.size for r in rows]}")
    return np.array(rows, dtype=float).reshape(len(rows), rows[0].size if rows else 0)


#: Why a level without the decay condition is not an invariance claim (appended to the messages).
NOT_INVARIANT = "without decay the level is purely geometric, not invariant (pass --geometric to compute it anyway)"


def decay_status(problem: LevelProblem) -> dict[str, Any]:
    r"""Whether ``K``, ``P``, ``kappa`` satisfy the decay condition
    :math:`(A+BK)^\top P + P(A+BK) \preceq -\kappa P` with :math:`\kappa > 0`, which makes every
    level set :math:`E(P, c)` forward invariant under :math:`v = Kz` (eq:CLF_derivative).

    The check is :func:`verify.gains.core.validate_gain`, in exact rationals on the decimals the
    problem's doubles spell. Without it the level of a problem is purely geometric: the largest
    :math:`E(P, c)` inside the constraint set, which trajectories may leave.

    Returns
    -------
    dict
        ``{"holds": True, "kappa": "0.01", "strict": bool, "kappa_max": float}``, or
        ``{"holds": False, "field": "K" or "kappa", "reason": "..."}``.
    """
    from fractions import Fraction

    from verify.gains.core import Gain, decay_rate, validate_gain

    kappa = Fraction(repr(problem.kappa))
    if kappa <= 0:
        return {"holds": False, "field": "kappa", "kappa": repr(problem.kappa),
                "reason": f"expected a decay rate > 0, found {problem.kappa!r}"}
    gain = Gain(name="problem", kind="preset", K_exact=tuple(problem.K.tolist()),
                P_exact=tuple(map(tuple, problem.P.tolist())), kappa_exact=kappa)
    try:
        chk = validate_gain(problem.A, problem.B, gain)
    except IllPosedError:
        try:
            best = f"{decay_rate(problem.A, problem.B, problem.K, problem.P):.6g}"
        except VerifyError:  # pragma: no cover - P was checked positive definite
            best = "undefined"
        return {"holds": False, "field": "K", "kappa": repr(problem.kappa),
                "reason": f"fails the decay condition (A+BK)'P + P(A+BK) <= -kappa P for this P and "
                          f"kappa = {problem.kappa!r} (largest kappa for this K and P: {best})"}
    return {"holds": True, "kappa": repr(problem.kappa), "strict": chk.decay_strict, "kappa_max": chk.kappa_max}


def check_decay(problem: LevelProblem, *, source: str = "problem") -> dict[str, Any]:
    """:func:`decay_status`, raising :class:`IllPosedError` (naming ``source`` and the field ``K``
    or ``kappa``) when the condition fails."""
    status = decay_status(problem)
    if not status["holds"]:
        raise IllPosedError(f"{source}: {status['field']}: {status['reason']}; {NOT_INVARIANT}")
    return status


@dataclass(frozen=True)
class LevelResult:
    """The level and how it was found.

    ``active`` says which piece attains it: ``{"kind": "network", "sign": +1/-1, ...}`` or
    ``{"kind": "workspace", "input": name, "side": "upper"/"lower"}``.
    """

    level: float
    witness: np.ndarray
    active: Mapping[str, Any]
    method: str
    seconds: float
    witness_output: float
    stats: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        w = np.array(self.witness, dtype=float)
        w.setflags(write=False)
        object.__setattr__(self, "witness", w)

    def to_dict(self) -> dict[str, Any]:
        return {
            "level": self.level,
            "witness": self.witness.tolist(),
            "witness_output": self.witness_output,
            "active": dict(self.active),
            "method": self.method,
            "seconds": self.seconds,
            "stats": dict(self.stats),
        }


# ----------------------------------------------------------------------------------------------
def workspace_faces(problem: LevelProblem) -> list[tuple[float, np.ndarray, dict[str, Any]]]:
    """Closed-form minima of z'Pz over each workspace exit half-space."""
    T, Pinv = problem.T, np.linalg.inv(problem.P)
    out = []
    for i, name in enumerate(problem.network.inputs):
        a = T[i]
        q = float(a @ Pinv @ a)
        for side, b, sgn in (("upper", problem.upper[i], 1.0), ("lower", problem.lower[i], -1.0)):
            if q <= 0 or not math.isfinite(b):
                continue
            z = b * (Pinv @ a) / q
            out.append((b * b / q, z, {"kind": "workspace", "input": name, "side": side, "value": float(b)}))
    return out


def _check_origin(problem: LevelProblem) -> None:
    y0 = float(problem.network.forward(np.zeros(problem.network.n_inputs)))
    if abs(y0) >= problem.bound:
        raise IllPosedError(
            f"network: |N(0)| = {abs(y0):.6g} >= u_bar/u_scale - epsilon = {problem.bound:.6g}; the origin itself "
            "violates the tightened constraint, so no level exists"
        )


def _best_face(problem: LevelProblem) -> tuple[float, np.ndarray, dict[str, Any]]:
    faces = workspace_faces(problem)
    if not faces:
        return math.inf, np.zeros(problem.n), {"kind": "none"}
    return min(faces, key=lambda f: f[0])


def _halfspace_lb(a: np.ndarray, b: float, Pinv: np.ndarray) -> float:
    """min z'Pz s.t. a'z >= b (0 when b <= 0, inf when a = 0 and b > 0)."""
    if b <= 0:
        return 0.0
    q = float(a @ Pinv @ a)
    return math.inf if q <= 0 else b * b / q


def level_qp(problem: LevelProblem, *, regions: Sequence[Any] | None = None) -> LevelResult:
    """The level by per-region QPs over the enumerated activation regions (eq:manyQPs)."""
    from verify.solvers.qp import solve_qp
    from verify.regions import enumerate_regions

    t0 = time.perf_counter()
    _check_origin(problem)
    if regions is None:
        regions = enumerate_regions(problem.network, problem.lower, problem.upper)
    T, P, beta = problem.T, problem.P, problem.bound
    Pinv = np.linalg.inv(P)
    best_val, best_z, best_active = _best_face(problem)
    cands = []
    for k, reg in enumerate(regions):
        c = np.asarray(reg.c, dtype=float)
        c0 = float(reg.c0)
        for sgn in (1.0, -1.0):
            a = sgn * (c @ T)
            rhs = beta - sgn * c0
            cands.append((_halfspace_lb(a, rhs, Pinv), k, sgn, a, rhs))
    cands.sort(key=lambda t: t[0])
    n_qp = 0
    for lb, k, sgn, a, rhs in cands:
        if lb >= best_val * (1 - PRUNE_RTOL):
            break
        reg = regions[k]
        G = np.asarray(reg.polytope.A, dtype=float) @ T
        h = np.asarray(reg.polytope.b, dtype=float)
        Arows = np.vstack([G, a[None, :]])
        rl = np.concatenate([np.full(len(h), -np.inf), [rhs]])
        ru = np.concatenate([h, [np.inf]])
        res = solve_qp(Arows, rl, ru, Q=2 * P)
        n_qp += 1
        if res.status == "infeasible":
            continue
        if res.status != "optimal" or res.x is None:
            raise SolverError(f"level: QP of region {k} ended with status {res.status}")
        if res.value < best_val:
            best_val, best_z = res.value, res.x
            best_active = {"kind": "network", "sign": int(sgn), "region": k,
                           "pattern": "".join("1" if s else "0" for s in reg.pattern)}
    return _finish(problem, best_val, best_z, best_active, "qp", t0,
                   {"regions": len(regions), "pieces": len(cands), "qps": n_qp})


def _finish(problem: LevelProblem, val: float, z: np.ndarray, active: Mapping[str, Any], method: str, t0: float,
            stats: dict[str, Any]) -> LevelResult:
    if not math.isfinite(val):
        raise IllPosedError("level: the safe set is unbounded in every direction (no face and no violating piece)")
    x = problem.T @ z
    y = float(problem.network.forward(x))
    if active.get("kind") == "network":
        miss = problem.bound - active["sign"] * y
        if miss > WITNESS_TOL:
            log.warning("level witness re-evaluates %.3g inside the bound", miss)
            stats["witness_doubt"] = miss
    value = float(z @ problem.P @ z)
    stats["value_reevaluated"] = value
    return LevelResult(level=float(val), witness=z, active=dict(active), method=method,
                       seconds=time.perf_counter() - t0, witness_output=y, stats=stats)


# ----------------------------------------------------------------------------------------------
def _layer_bounds(problem: LevelProblem, cap: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Pre-activation bounds of every hidden layer over box ∩ {z'Pz <= cap}, padded outward."""
    from verify.bounds.core import interval_bounds

    net, T = problem.network, problem.T
    base = interval_bounds(net, problem.lower, problem.upper)
    layers = [(np.array(l, dtype=float), np.array(u, dtype=float)) for l, u in zip(base.lower, base.upper)]
    if math.isfinite(cap):
        Pinv = np.linalg.inv(problem.P)
        W0 = net.weights[0] @ T
        r = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", W0, Pinv, W0), 0.0) * cap)
        pad = BIGM_PAD * (1.0 + np.abs(net.biases[0]) + r)
        l0 = np.maximum(layers[0][0], net.biases[0] - r - pad)
        u0 = np.minimum(layers[0][1], net.biases[0] + r + pad)
        layers[0] = (l0, u0)
        # propagate the (possibly tighter) first-layer bounds by interval arithmetic
        lo, hi = np.maximum(l0, 0), np.maximum(u0, 0)
        for k in range(1, len(layers)):
            W, b = net.weights[k], net.biases[k]
            Wp, Wn = np.maximum(W, 0), np.minimum(W, 0)
            ll, uu = Wp @ lo + Wn @ hi + b, Wp @ hi + Wn @ lo + b
            pad = BIGM_PAD * (1.0 + np.abs(ll) + np.abs(uu))
            l = np.maximum(layers[k][0], ll - pad)
            u = np.minimum(layers[k][1], uu + pad)
            layers[k] = (l, u)
            lo, hi = np.maximum(l, 0), np.maximum(u, 0)
    return layers


def _ray_incumbent(problem: LevelProblem, *, directions: int = 512, seed: int = 0,
                   steps: int = 40) -> tuple[float, np.ndarray, dict[str, Any]] | None:
    """A violating point found by casting rays from the origin (forward passes only, no use of
    the region enumeration): along each direction, the smallest scale at which the network leaves
    the tightened bound inside the workspace, by bisection. Its z'Pz is an upper bound on the level
    (an incumbent) that lets the branch and bound intersect neuron bounds with a smaller ellipsoid."""
    rng = np.random.default_rng(seed)
    n, T, beta = problem.n, problem.T, problem.bound
    L = np.linalg.cholesky(np.linalg.inv(problem.P))
    D = rng.normal(size=(directions, n))
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    Z = D @ L.T  # z'Pz = 1 on each row
    X = Z @ T.T
    with np.errstate(divide="ignore", invalid="ignore"):
        up = np.where(X > 0, problem.upper / X, np.where(X < 0, problem.lower / X, np.inf))
    t_face = np.min(up, axis=1)  # scale at which the ray leaves the workspace
    ok = np.isfinite(t_face)
    if not np.any(ok):
        return None
    Z, X, t_face = Z[ok], X[ok], t_face[ok]
    out = np.abs(problem.network.forward(X * t_face[:, None])) >= beta
    if not np.any(out):
        return None
    Z, X, hi = Z[out], X[out], t_face[out]
    lo = np.zeros_like(hi)
    for _ in range(steps):
        mid = (lo + hi) / 2
        bad = np.abs(problem.network.forward(X * mid[:, None])) >= beta
        hi = np.where(bad, mid, hi)
        lo = np.where(bad, lo, mid)
    k = int(np.argmin(hi))
    z = Z[k] * hi[k]
    y = float(problem.network.forward(T @ z))
    if abs(y) < beta:  # bisection ends on the violating side; guard against rounding
        return None
    return float(z @ problem.P @ z), z, {"kind": "network", "sign": 1 if y > 0 else -1, "source": "ray"}


def level_miqp(problem: LevelProblem, *, time_limit: float | None = None, node_limit: int = 200000) -> LevelResult:
    """The level by exact branch and bound over the big-M encoding (eq:InvarianceMIQP).

    The initial incumbent is the better of the closed-form workspace faces and a ray-cast violating
    point (:func:`_ray_incumbent`); every optimum lies in the ellipsoid of the incumbent, which
    tightens the big-M bounds and fixes many neurons before branching."""
    from verify.solvers.qp import QPModel

    t0 = time.perf_counter()
    _check_origin(problem)
    best_val, best_z, best_active = _best_face(problem)
    ray = _ray_incumbent(problem)
    if ray is not None and ray[0] < best_val:
        best_val, best_z, best_active = ray
    net, T, P, beta, n = problem.network, problem.T, problem.P, problem.bound, problem.n
    layers = _layer_bounds(problem, best_val)
    widths = [len(l) for l, _ in layers]
    # column layout: z (n) | h per hidden neuron | delta per unstable neuron
    h_off = np.cumsum([n] + widths[:-1]).tolist()
    unstable = [(k, j) for k, (l, u) in enumerate(layers) for j in range(len(l)) if l[j] < 0 < u[j]]
    d_col = {kj: n + sum(widths) + i for i, kj in enumerate(unstable)}
    N = n + sum(widths) + len(unstable)
    rows: list[np.ndarray] = []
    rl: list[float] = []
    ru: list[float] = []
    col_lo = np.full(N, -np.inf)
    col_hi = np.full(N, np.inf)

    def row() -> np.ndarray:
        return np.zeros(N)

    d = net.n_inputs
    for i in range(d):  # workspace box on the network inputs
        r = row()
        r[:n] = T[i]
        rows.append(r)
        rl.append(problem.lower[i])
        ru.append(problem.upper[i])
    for k, (l, u) in enumerate(layers):
        W, b = net.weights[k], net.biases[k]
        for j in range(len(l)):
            hc = h_off[k] + j
            pre = row()  # coefficients of W_kj . prev (without bias)
            if k == 0:
                pre[:n] = W[j] @ T
            else:
                pre[h_off[k - 1]: h_off[k - 1] + widths[k - 1]] = W[j]
            if u[j] <= 0:  # stably inactive
                col_lo[hc], col_hi[hc] = 0.0, 0.0
                continue
            if l[j] >= 0:  # stably active: h = pre + b
                r = -pre
                r[hc] = 1.0
                rows.append(r)
                rl.append(b[j])
                ru.append(b[j])
                col_lo[hc], col_hi[hc] = max(0.0, l[j]), u[j]
                continue
            col_lo[hc], col_hi[hc] = 0.0, u[j]
            dc = d_col[(k, j)]
            col_lo[dc], col_hi[dc] = 0.0, 1.0
            r = -pre
            r[hc] = 1.0  # h - pre >= b
            rows.append(r)
            rl.append(b[j])
            ru.append(np.inf)
            r = -pre
            r[hc] = 1.0
            r[dc] = -l[j]  # h - pre - l*delta <= b - l
            rows.append(r)
            rl.append(-np.inf)
            ru.append(b[j] - l[j])
            r = row()
            r[hc] = 1.0
            r[dc] = -u[j]  # h - u*delta <= 0
            rows.append(r)
            rl.append(-np.inf)
            ru.append(0.0)
    out_row = row()
    last = len(layers) - 1
    out_row[h_off[last]: h_off[last] + widths[last]] = net.weights[-1][0]
    b_out = float(net.biases[-1][0])
    rows.append(out_row)
    rl.append(beta - b_out)  # replaced per sign below
    ru.append(np.inf)
    if math.isfinite(best_val):
        # no point with z'Pz below the incumbent lies outside the ellipsoid's bounding box;
        # bounding the free z columns also steadies HiGHS's QP solver
        half = np.sqrt(best_val * np.diag(np.linalg.inv(P))) * (1 + 1e-9) + 1e-12
        col_lo[:n], col_hi[:n] = -half, half
    A = np.vstack(rows)
    d_cols = np.array([d_col[kj] for kj in unstable], dtype=np.int32)
    nodes = 0
    solver_errors = 0
    timed_out = False
    for sgn in (1.0, -1.0):
        A[-1] = sgn * out_row
        rl[-1] = beta - sgn * b_out
        model = QPModel(A, rl, ru, col_lo, col_hi, Q=2 * P)
        heap: list[tuple[float, int, tuple[float, ...], tuple[float, ...]]] = []
        tie = 0
        heapq.heappush(heap, (0.0, tie, tuple([0.0] * len(d_cols)), tuple([1.0] * len(d_cols))))
        while heap:
            lb, _, lo_b, hi_b = heapq.heappop(heap)
            if lb >= best_val * (1 - PRUNE_RTOL):
                continue
            if time_limit is not None and time.perf_counter() - t0 > time_limit:
                timed_out = True
                break
            if nodes >= node_limit:
                timed_out = True
                break
            nodes += 1
            model.set_col_bounds(d_cols, lo_b, hi_b)
            res = model.solve()
            if res.status == "infeasible":
                continue
            if res.status != "optimal" or res.x is None:
                free = [i for i in range(len(d_cols)) if lo_b[i] != hi_b[i]]
                if res.status not in ("error", "iteration_limit") or not free:
                    raise SolverError(f"level (miqp): QP relaxation ended with status {res.status}")
                # HiGHS's QP solver occasionally fails on a relaxation; without a bound the node
                # cannot be pruned, so branch on a free binary and keep the parent's bound
                solver_errors += 1
                for v in (0.0, 1.0):
                    lo_c, hi_c = list(lo_b), list(hi_b)
                    lo_c[free[0]] = hi_c[free[0]] = v
                    tie += 1
                    heapq.heappush(heap, (lb, tie, tuple(lo_c), tuple(hi_c)))
                continue
            if res.value >= best_val * (1 - PRUNE_RTOL):
                continue
            x = res.x
            dv = x[d_cols] if len(d_cols) else np.zeros(0)
            frac = np.abs(dv - np.round(dv))
            if len(dv) == 0 or frac.max() <= INTEGRAL_TOL:
                rounded = np.round(dv)
                if len(dv) and np.any(np.asarray(lo_b) != np.asarray(hi_b)):
                    model.set_col_bounds(d_cols, rounded, rounded)
                    res2 = model.solve()
                    if res2.status != "optimal" or res2.x is None:
                        continue
                    x, val = res2.x, res2.value
                else:
                    val = res.value
                if val < best_val:
                    best_val, best_z = val, x[:n].copy()
                    pattern = []
                    for k, (l, u) in enumerate(layers):
                        for j in range(len(l)):
                            pattern.append("1" if (u[j] > 0 and (l[j] >= 0 or rounded[unstable.index((k, j))] > 0.5)) else "0")
                    best_active = {"kind": "network", "sign": int(sgn), "pattern": "".join(pattern)}
                continue
            # branch on the binary whose relaxed ReLU is most violated (h - max(pre, 0), weighted
            # by the neuron's output weight where it feeds the output directly); ties and zero
            # violations fall back to the most fractional binary
            score = np.zeros(len(unstable))
            for ui, (k, j) in enumerate(unstable):
                if frac[ui] <= INTEGRAL_TOL:
                    continue
                prev = T @ x[:n] if k == 0 else x[h_off[k - 1]: h_off[k - 1] + widths[k - 1]]
                pre = float(net.weights[k][j] @ prev + net.biases[k][j])
                viol = x[h_off[k] + j] - max(pre, 0.0)
                wgt = abs(float(net.weights[-1][0][j])) if k == last else 1.0
                score[ui] = viol * wgt
            i = int(np.argmax(score)) if score.max() > 1e-12 else int(np.argmax(frac))
            for v in (0.0, 1.0):
                lo_c = list(lo_b)
                hi_c = list(hi_b)
                lo_c[i] = hi_c[i] = v
                tie += 1
                heapq.heappush(heap, (res.value, tie, tuple(lo_c), tuple(hi_c)))
        if timed_out:
            break
    if timed_out:
        raise SolverError(f"level (miqp): budget exhausted after {nodes} nodes; the level is not proven optimal")
    return _finish(problem, best_val, best_z, best_active, "miqp", t0,
                   {"nodes": nodes, "binaries": len(unstable), "hidden": int(sum(widths)),
                    "relaxation_errors": solver_errors})


METHODS: dict[str, Callable[..., LevelResult]] = {"qp": level_qp, "miqp": level_miqp}


def compute_level(problem: LevelProblem, *, method: str = "qp", **kwargs: Any) -> LevelResult:
    """Dispatch to one of :data:`METHODS`."""
    if method not in METHODS:
        raise InputError(f"method: expected one of {sorted(METHODS)}, found '{method}'")
    return METHODS[method](problem, **kwargs)
