"""Exact extremes by MILP: the output range of a network over a box, and per-neuron MILP bounds.

:func:`output_range` solves two MILPs (minimise and maximise the output over the big-M encoding
with LP-tightened bounds, gap 0) and re-evaluates each arg point with ``net.forward``. The result
is plain data: the toolkit never sees a solver object. :func:`milp_tightened_bounds` tightens the
neurons still unstable after LP tightening by per-neuron MILPs (:func:`neuron_extreme`) with a
time/node budget: the MIP dual bound, padded (valid also on a limit, but a floating-point value,
hence ``MILP_BOUND_PAD``). The models are built by :mod:`verify.encoding.bigm` and solved by
:func:`verify.solvers.highs.solve_model`.

What makes the MILPs fast (all exact; measured in ``bench/bench_milp.py`` against an OMLT-style
big-M with interval bounds and a binary per neuron):

* LP-tightened bounds with a small LP branch-and-bound per bound (``split_budget``): tighter
  big-M constants and more stable neurons (no binary);
* the objective-aware reduction of the last hidden layer (:mod:`verify.encoding.bigm`): about
  half of that layer's binaries are not needed for one sense;
* an incumbent from sampling plus one LP per best activation cell (:func:`best_sample`), given
  to HiGHS both as a MIP start and as the valid cut ``y >= s - margin``.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from verify.bounds.interval import interval_bounds, propagate
from verify.bounds.lp import lp_tightened_bounds
from verify.bounds.types import NeuronBounds, check_box
from verify.encoding.bigm import EncodedNetwork, neuron_model, output_model
from verify.errors import InputError
from verify.network.core import ReluNetwork
from verify.numeric import tolerances as tol
from verify.numeric.arrays import readonly_or_none
from verify.solvers.highs import SolveResult, solve_model
from verify.solvers.options import check_limit, check_nonneg

logger = logging.getLogger(__name__)

__all__ = [
    "ExtremeResult",
    "RangeResult",
    "best_sample",
    "milp_tightened_bounds",
    "network_extreme",
    "neuron_extreme",
    "output_range",
]

ExtremeStatus = Literal["optimal", "inaccurate", "infeasible", "unbounded", "time_limit", "node_limit", "error"]


@dataclass(frozen=True, eq=False)
class ExtremeResult:
    """The minimum or maximum of the network output over a box, by one MILP.

    Attributes
    ----------
    sense
        ``'min'`` or ``'max'``.
    status
        The solver status (see :class:`verify.solvers.highs.SolveResult`), or ``'inaccurate'`` when
        the solver said optimal but the re-evaluated output at its arg point differs from its
        objective by more than the tolerance.
    value
        The MILP objective at the incumbent.
    bound
        The proven bound: ``min >= bound`` (``max <= bound``), the MILP dual bound intersected with
        the LP/interval output bound; valid whatever the status (``None`` only without any).
    point
        The incumbent's input, clipped to the box (``None`` without an incumbent).
    point_value
        ``net.forward(point)``: an output value attained in the box (a witness).
    time
        Solver seconds.
    nodes, iterations
        Branch-and-bound nodes and simplex iterations reported by HiGHS (deterministic work).
    """

    sense: Literal["min", "max"]
    status: ExtremeStatus
    value: float | None
    bound: float | None
    point: np.ndarray | None
    point_value: float | None
    time: float
    nodes: int | None = None
    iterations: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "point", readonly_or_none(self.point))

    @property
    def optimal(self) -> bool:
        """Whether the status is ``'optimal'``."""
        return self.status == "optimal"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, ExtremeResult) and self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]

    def to_dict(self) -> dict[str, Any]:
        """The value as JSON-ready data."""
        return {
            "sense": self.sense,
            "status": self.status,
            "value": self.value,
            "bound": self.bound,
            "point": None if self.point is None else self.point.tolist(),
            "point_value": self.point_value,
            "time": self.time,
            "nodes": self.nodes,
            "iterations": self.iterations,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ExtremeResult:
        """The inverse of :meth:`to_dict`."""
        pt = d.get("point")
        return cls(d["sense"], d["status"], d.get("value"), d.get("bound"),
                   None if pt is None else np.asarray(pt, dtype=float), d.get("point_value"),
                   float(d.get("time", 0.0)), d.get("nodes"), d.get("iterations"))


@dataclass(frozen=True, eq=False)
class RangeResult:
    """Minimum and maximum of the network output over a box.

    Attributes
    ----------
    minimum, maximum
        The two MILP results.
    status
        ``'optimal'`` when both are optimal; ``'inaccurate'`` when one is inaccurate (and none
        failed otherwise); ``'inconclusive'`` in every other case (time limit, error...).
    n_binaries
        Binaries of the (max, min) MILPs.
    bounds_method
        How the big-M bounds were computed.
    """

    minimum: ExtremeResult
    maximum: ExtremeResult
    status: Literal["optimal", "inaccurate", "inconclusive"]
    n_binaries: tuple[int, int]
    bounds_method: str

    @property
    def lower(self) -> float | None:
        """Proven lower bound of the output over the box."""
        return self.minimum.bound

    @property
    def upper(self) -> float | None:
        """Proven upper bound of the output over the box."""
        return self.maximum.bound

    def __eq__(self, other: object) -> bool:
        return isinstance(other, RangeResult) and self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]

    def to_dict(self) -> dict[str, Any]:
        """The value as JSON-ready data."""
        return {
            "status": self.status,
            "minimum": self.minimum.to_dict(),
            "maximum": self.maximum.to_dict(),
            "n_binaries": list(self.n_binaries),
            "bounds_method": self.bounds_method,
        }


def _affine_cell(net: ReluNetwork, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """The activation cell of ``x`` as ``G x <= g`` and the network's affine piece ``c x + c0`` there."""
    d = net.n_inputs
    M, mv = np.eye(d), np.zeros(d)
    G: list[np.ndarray] = []
    g: list[np.ndarray] = []
    h = x
    for W, b in zip(net.weights[:-1], net.biases[:-1]):
        A, a = W @ M, W @ mv + b
        pre = W @ h + b
        on = pre > 0
        sign = np.where(on, -1.0, 1.0)  # active: -(A x + a) <= 0; inactive: A x + a <= 0
        G.append(sign[:, None] * A)
        g.append(-sign * a)
        M, mv = A * on[:, None], a * on
        h = np.maximum(pre, 0.0)
    c = (net.weights[-1] @ M)[0]
    c0 = float((net.weights[-1] @ mv + net.biases[-1])[0])
    if G:
        return np.vstack(G), np.concatenate(g), c, c0
    return np.zeros((0, d)), np.zeros(0), c, c0


def best_sample(
    net: ReluNetwork,
    lo: np.ndarray,
    hi: np.ndarray,
    sense: Literal["min", "max"],
    *,
    n_samples: int = 2048,
    n_ascents: int = 4,
    seed: int = 0,
) -> tuple[np.ndarray, float]:
    """A good point for ``sense`` and its forward value: the best of corners, centre and seeded
    uniform samples, then improved by an LP over the activation cell of each of the best few.

    The value is ``net.forward`` at a point of the box (a witness), whatever the LP accuracy.
    """
    from verify.solvers.lp import HighsLP

    d = lo.size
    rng = np.random.default_rng(seed)
    parts = [(lo + hi)[None, :] / 2, rng.uniform(lo, hi, size=(n_samples, d))]
    if d <= 10:
        idx = np.arange(2**d)[:, None] >> np.arange(d)[None, :] & 1
        parts.append(np.where(idx == 1, hi, lo))
    X = np.vstack(parts)
    y = net.forward(X)
    sgn = 1.0 if sense == "max" else -1.0
    order = np.argsort(-sgn * y)
    best_x, best_y = X[order[0]], float(y[order[0]])
    for i in order[:n_ascents]:
        G, g, c, _ = _affine_cell(net, X[i])
        if G.shape[0] == 0:
            G, g = np.zeros((1, d)), np.zeros(1)
        lp = HighsLP(G, np.full(g.size, -np.inf), g, lo, hi)
        res = lp.solve(c, sense=sense)
        if res.status != "optimal" or res.x is None:
            continue
        xc = np.clip(res.x, lo, hi)
        yc = float(net.forward(xc))
        if sgn * yc > sgn * best_y:
            best_x, best_y = xc, yc
    return best_x, best_y


def _set_start(net: ReluNetwork, nb: EncodedNetwork, x: np.ndarray) -> None:
    """Set every variable of the block to its value at the input ``x`` (a feasible MIP start)."""
    pres = net.pre_activations(x)
    for xi, v in zip(nb.inputs, x):
        xi.set_value(float(v))
    for (k, j), z in nb.activations.items():
        if not z.fixed:
            z.set_value(max(float(pres[k][0, j]), 0.0), skip_validation=True)
    for (k, j), d in nb.binaries.items():
        d.set_value(1.0 if pres[k][0, j] > 0 else 0.0)
    nb.output.set_value(float(net.forward(x)), skip_validation=True)


def network_extreme(
    net: ReluNetwork,
    bounds: NeuronBounds,
    *,
    sense: Literal["min", "max"],
    time_limit: float | None = None,
    node_limit: int | None = None,
    point_tol: float = tol.MILP_POINT_TOL,
    objective_reduction: bool = True,
    incumbent_cut: bool = True,
    cut_margin: float = tol.INCUMBENT_CUT_MARGIN,
) -> tuple[ExtremeResult, int]:
    """Minimise or maximise the output over the box of ``bounds`` by one MILP.

    Returns the result and the number of binaries. ``objective_reduction`` drops the binaries of
    last-layer neurons that cannot matter for this sense (see :mod:`verify.encoding.bigm`).
    ``incumbent_cut`` adds the valid cut ``y >= s - margin`` (max; ``y <= s + margin`` for min),
    where ``s`` is the value of :func:`best_sample` (the optimum satisfies it), and passes the
    sample point, completed through the network, as a MIP start: the solver prunes from the first
    node and skips most of its primal heuristics. Without a MILP incumbent (a time limit),
    ``point`` is that sample.
    """
    if sense not in ("min", "max"):
        raise InputError(f"sense: expected 'min' or 'max', found {sense!r}")
    lo, hi = bounds.input_lower, bounds.input_upper
    sample = None
    cut = None
    if incumbent_cut:
        sample = best_sample(net, lo, hi, sense)
        s = sample[1]
        margin = cut_margin * (1.0 + abs(s))
        cut = s - margin if sense == "max" else s + margin
    m, nb = output_model(net, bounds, sense=sense, objective_reduction=objective_reduction, cut=cut)
    if sample is not None:
        _set_start(net, nb, sample[0])
    res = solve_model(m, point_vars=nb.inputs, time_limit=time_limit, node_limit=node_limit,
                      warmstart=incumbent_cut)
    return _extreme_from(net, res, sense, lo, hi, bounds, point_tol, sample), nb.n_binaries


def _extreme_from(
    net: ReluNetwork,
    res: SolveResult,
    sense: Literal["min", "max"],
    lo: np.ndarray,
    hi: np.ndarray,
    bounds: NeuronBounds,
    point_tol: float,
    sample: tuple[np.ndarray, float] | None = None,
) -> ExtremeResult:
    status: ExtremeStatus = res.status
    point = None
    pv = None
    if res.point is None and sample is not None:
        point, pv = sample
    if res.point is not None:
        point = np.clip(res.point, lo, hi)
        pv = float(net.forward(point))
        if status == "optimal" and res.value is not None and abs(pv - res.value) > point_tol * (1.0 + abs(res.value)):
            logger.warning("MILP %s %.12g but the forward pass at its point gives %.12g: inaccurate", sense, res.value, pv)
            status = "inaccurate"
    # the proven bound, intersected with the (valid) output bound of the encoding
    if sense == "max":
        bound = bounds.output_upper if res.bound is None else min(res.bound, bounds.output_upper)
    else:
        bound = bounds.output_lower if res.bound is None else max(res.bound, bounds.output_lower)
    if res.status == "infeasible":
        # the box is not empty: an 'infeasible' MILP is a numerical failure here, not a proof
        logger.warning("MILP %s reported infeasible over a non-empty box", sense)
        status = "error"
        bound = bounds.output_upper if sense == "max" else bounds.output_lower
    return ExtremeResult(sense, status, res.value, bound, point, pv, res.time, res.nodes, res.iterations)


def output_range(
    net: ReluNetwork,
    lower: ArrayLike,
    upper: ArrayLike,
    *,
    time_limit: float | None = None,
    bounds: NeuronBounds | None = None,
    tighten: Literal["lp", "interval"] = "lp",
    split_budget: int = 16,
    point_tol: float = tol.MILP_POINT_TOL,
    objective_reduction: bool = True,
    incumbent_cut: bool = True,
) -> RangeResult:
    """The exact minimum and maximum of the network output over the box ``[lower, upper]``.

    Two MILPs (gap 0) over the big-M encoding; each arg point is re-evaluated with ``net.forward``.

    Parameters
    ----------
    net
        The network.
    lower, upper
        The input box.
    time_limit
        Seconds per MILP, ``None`` for none. On the limit the status is ``'inconclusive'`` (the
        bounds stay valid).
    bounds
        Precomputed neuron bounds for this box (default: computed per ``tighten``).
    tighten
        ``'lp'`` (:func:`verify.bounds.lp_tightened_bounds`, default) or ``'interval'``.
    split_budget
        LPs per neuron bound for ``tighten='lp'`` (see :func:`verify.bounds.lp_tightened_bounds`).
    point_tol
        Tolerance of the re-evaluation check (``tolerances.MILP_POINT_TOL``).
    objective_reduction
        Drop binaries that cannot matter for each sense (exact; see :mod:`verify.encoding.bigm`).
    incumbent_cut
        Add the valid cut from the best sampled value (see :func:`network_extreme`).

    Returns
    -------
    RangeResult
    """
    lo, hi = check_box(net, lower, upper)
    time_limit = check_limit("time_limit", time_limit)
    if not (isinstance(point_tol, (int, float)) and not isinstance(point_tol, bool) and point_tol >= 0 and math.isfinite(point_tol)):
        raise InputError(f"point_tol: expected a finite number >= 0, found {point_tol!r}")
    if tighten not in ("lp", "interval"):
        raise InputError(f"tighten: expected 'lp' or 'interval', found {tighten!r}")
    if bounds is None:
        if tighten == "lp":
            bounds = lp_tightened_bounds(net, lo, hi, split_budget=split_budget)
        else:
            bounds = interval_bounds(net, lo, hi)
    else:
        bounds.check_network(net)
        if not (np.array_equal(bounds.input_lower, lo) and np.array_equal(bounds.input_upper, hi)):
            raise InputError("bounds: computed for another box")
    opts: dict[str, Any] = {"time_limit": time_limit, "point_tol": point_tol,
                            "objective_reduction": objective_reduction, "incumbent_cut": incumbent_cut}
    mx, nmax = network_extreme(net, bounds, sense="max", **opts)  # type: ignore[arg-type]
    mn, nmin = network_extreme(net, bounds, sense="min", **opts)  # type: ignore[arg-type]
    statuses = {mx.status, mn.status}
    if statuses == {"optimal"}:
        status: Literal["optimal", "inaccurate", "inconclusive"] = "optimal"
    elif statuses <= {"optimal", "inaccurate"}:
        status = "inaccurate"
    else:
        status = "inconclusive"
    return RangeResult(mn, mx, status, (nmax, nmin), bounds.method)


def neuron_extreme(
    net: ReluNetwork,
    bounds: NeuronBounds,
    layer: int,
    neuron: int,
    *,
    sense: Literal["min", "max"],
    time_limit: float | None = None,
    node_limit: int | None = None,
) -> SolveResult:
    """Minimise or maximise the pre-activation of ``(layer, neuron)`` (``layer`` = the last layer
    for the output) over the big-M encoding of the layers before it. ``bound`` of the result is
    the MIP dual bound (valid on a limit too)."""
    if sense not in ("min", "max"):
        raise InputError(f"sense: expected 'min' or 'max', found {sense!r}")
    m, nb, constant = neuron_model(net, bounds, layer, neuron, sense=sense)
    if constant is not None:  # no active input reaches this neuron
        return SolveResult("optimal", constant, constant, None, 0.0, sense, "constant objective")
    return solve_model(m, point_vars=nb.inputs, time_limit=time_limit, node_limit=node_limit)


def milp_tightened_bounds(
    net: ReluNetwork,
    b: NeuronBounds,
    *,
    time_limit: float | None = None,
    node_limit: int | None = None,
    pad: float = tol.MILP_BOUND_PAD,
) -> NeuronBounds:
    """Tighten each neuron of layers >= 2 still unstable (and the output) by MILP.

    Layer by layer, two MILPs per neuron (:func:`neuron_extreme`) over the big-M encoding of the
    previous layers, with this budget each; the MIP dual bound (valid also on a limit) is padded
    by ``pad * (1 + |bound|)`` and intersected with the bound given. After each layer the later
    layers' interval bounds are recomputed and intersected too. Typically run on the result of
    :func:`verify.bounds.lp.lp_tightened_bounds`.

    Parameters
    ----------
    net
        The network.
    b
        Valid bounds of ``net`` over the box (their box is the MILPs' box).
    time_limit
        Seconds per MILP, ``None`` for none.
    node_limit
        Branch-and-bound nodes per MILP, ``None`` for none.
    pad
        Relative and absolute padding of MILP bounds (``tolerances.MILP_BOUND_PAD``; larger is
        safer: the MIP dual bound is a floating-point value).

    Returns
    -------
    NeuronBounds
        With ``method='milp'``, enclosed by ``b``.

    Raises
    ------
    InputError
        A limit that is not positive, or a negative ``pad``.
    """
    pad = check_nonneg("pad", pad)
    time_limit = check_limit("time_limit", time_limit)
    if node_limit is not None and (isinstance(node_limit, bool) or not isinstance(node_limit, int) or node_limit < 1):
        raise InputError(f"node_limit: expected a positive integer, found {node_limit!r}")
    b.check_network(net)
    lowers = [np.array(a) for a in b.lower]
    uppers = [np.array(a) for a in b.upper]
    out_lo, out_hi = b.output_lower, b.output_upper
    L = len(net.weights)
    lo, hi = b.input_lower, b.input_upper
    for k in range(1, L):
        cur = NeuronBounds(lo, hi, tuple(lowers), tuple(uppers), out_lo, out_hi, "milp", b.stable_tol)
        todo = [0] if k == L - 1 else [int(j) for j in np.nonzero(cur.unstable[k])[0]]
        for j in todo:
            for sense in ("min", "max"):
                res = neuron_extreme(net, cur, k, j, sense=sense, time_limit=time_limit, node_limit=node_limit)
                if res.bound is None or res.status not in ("optimal", "time_limit", "node_limit"):
                    continue  # 'infeasible' over a non-empty box is a numerical failure: bound kept
                margin = pad * (1.0 + abs(res.bound))
                if k == L - 1:
                    if sense == "min":
                        out_lo = max(out_lo, res.bound - margin)
                    else:
                        out_hi = min(out_hi, res.bound + margin)
                elif sense == "min":
                    lowers[k][j] = max(lowers[k][j], res.bound - margin)
                else:
                    uppers[k][j] = min(uppers[k][j], res.bound + margin)
        if k < L - 1:
            out_lo, out_hi = propagate(net, lo, hi, lowers, uppers, k + 1, within=(out_lo, out_hi))
    return NeuronBounds(lo, hi, tuple(lowers), tuple(uppers), out_lo, out_hi, "milp", b.stable_tol)
