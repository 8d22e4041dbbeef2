r"""The approximation error bound: a certified epsilon, a witness, and a counterexample search.

The network :math:`N` approximates the target :math:`t = \varphi_u / u_s` (``u_s`` = ``u_scale``) on
the workspace box :math:`Z_w` (over the network inputs). Write :math:`g = t - N`. This module
answers three questions about :math:`\sup_{Z_w} |g|`.

Certified upper bound (:func:`certify_epsilon`)
-----------------------------------------------
Branch and bound over boxes, bisected at their midpoints along one input per split, so that the
tree is exactly the pre-order format of the trusted kernel
(:meth:`verify.check.kernel.Certificate.check_epsilon`). On a box
:math:`B = [m - r, m + r]`, Lebourg's mean-value theorem for the locally Lipschitz :math:`g` gives,
for every :math:`x \in B`, some :math:`\xi` on the segment :math:`[m, x]` with
:math:`g(x) - g(m) \in \langle \partial_C g(\xi), x - m \rangle`, and
:math:`\partial_C g(\xi) \subseteq \nabla t(B) - \partial_C N(B)`, hence

.. math::
    \sup_{x \in B} |g(x)| \;\le\; |g(m)| + \sum_i \big|\, [\nabla t]_i(B) - [\partial_C N]_i(B) \,\big|\, r_i ,

where :math:`\nabla t(B)` is a forward-mode ``arb`` enclosure of the gradient of the target over
the box and :math:`\partial_C N(B)` the interval Clarke enclosure of the network (a ReLU whose
pre-activation may change sign on :math:`B` has derivative in :math:`[0, 1]`;
:math:`|\cdot|` of an interval is its largest magnitude). The kernel evaluates exactly this
enclosure; the search here steers with a vectorised floating-point imitation of it (same
operations, ball arithmetic in doubles) and then re-evaluates every leaf rigorously with ``arb``
(outward rounding, the kernel's operations at the kernel's precision, a Clarke enclosure that is
never tighter than the kernel's). The published epsilon is the largest rigorous leaf bound times
:math:`1 + \texttt{EPSILON\_MARGIN}`, rounded up to ``EPSILON_DIGITS`` significant decimals.

The lower bound is a witness :math:`\hat x` with :math:`|g(\hat x)| \ge L`, evaluated rigorously
(``arb`` for :math:`t`, exact rationals for :math:`N`): sampled points, box midpoints, and local
maximisation (L-BFGS-B with the piecewise gradient). The box with the largest bound is refined
(in batches) until :math:`\varepsilon / L \le` ``target_ratio`` or the budget ends.

Counterexample search (:func:`search_error_counterexample`)
-----------------------------------------------------------
A second pass, independent of the box tree: on each box :math:`B` of a partition, the affine
function :math:`\ell(x) = c_0 + a^\top (x - m)` (:math:`a \approx \nabla t(m)`,
:math:`c_0 \approx t(m)`) satisfies :math:`-\rho_- \le t - \ell \le \rho_+` on :math:`B` with the
rigorous (Taylor, interval Hessian :math:`H(B)`, :math:`h = x - m`, :math:`|h_i| \le r_i`)

.. math::
    \rho_\pm = |t(m) - c_0| + \sum_i |\partial_i t(m) - a_i|\, r_i
        + \tfrac12 \Big( \sum_i \max(0, \pm H_{ii}(B))\, r_i^2 + \sum_{i \ne j} |H_{ij}(B)|\, r_i r_j \Big),

each capped by the first-order :math:`|t(m) - c_0| + \sum_i \sup_B |\partial_i t - a_i|\, r_i`;
so :math:`\ell - \rho_-` and :math:`\ell + \rho_+` are under- and over-estimators and

.. math::
    \sup_B (N - t) \le \max_{x \in B} \big(N(x) - a^\top x\big) + a^\top m - c_0 + \rho_-, \qquad
    \sup_B (t - N) \le \max_{x \in B} \big(a^\top x - N(x)\big) + c_0 - a^\top m + \rho_+ .

Each maximum is one MILP (big-M encoding, HiGHS, gaps 0) of a ReLU network: :math:`\pm N` with one
extra, always active, pass-through neuron carrying :math:`\mp a^\top x` (built here; solved by
:func:`verify.encoding.extremes.network_extreme`). An optimum point is a *candidate*: it is re-evaluated
(``forward_exact`` and ``arb``) and reported as ``'refuted'`` only if the re-evaluated error exceeds
the claim. When every box's bound is at most the claim, the claim holds (``'verified'``, up to the
MILP's floating-point tolerances, covered by ``MILP_MARGIN_*``); boxes whose bound exceeds it are
bisected where the Hessian term is largest. Cheaper bounds come first on each box: a sampled
lower estimate of the right-hand side (above the claim: bisect at once), the interval and LP
bounds of the tilted network, and only then the MILP. A time limit or a non-optimal solve gives
``'inconclusive'``.

The grid estimate of the paper (:func:`grid_estimate`) is kept as the direct baseline: it is a
*lower* estimate of the sup, never a bound.

Cost
----
The enclosure is first order wherever a box straddles a ReLU kink: the Clarke enclosure then
contains the gradients of both pieces, so such boxes must be thin across the kink (about
``(epsilon - |g(m)|) / |w_out w_in|``). Leaves concentrate along kinks where the error is large;
for the shipped Quad1D network about 70 % of the leaves at ratio 1.01 straddle one kink. The
greedy choice of the split dimension (the largest term :math:`|dg_i| r_i`) matched the optimal
dyadic tree on the sub-boxes where that was checked exhaustively. A maximum of the error lying
*on* a kink (a ridge) makes a ratio close to 1 expensive.
"""

from __future__ import annotations

import dataclasses
import heapq
import itertools
import logging
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from decimal import ROUND_CEILING, ROUND_FLOOR, Decimal, localcontext
from fractions import Fraction
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from flint import arb, ctx, fmpq

from verify.numeric.exact import exact_str
from verify.errors import DimensionError, DomainError, InputError, SolverError, Verdict
from verify.model.expr import Add, Call, Div, Expr, Mul, Neg, Num, Pow, Sub, Var
from verify.model.spec import exact_number
from verify.network.core import ReluNetwork

if TYPE_CHECKING:  # pragma: no cover
    from verify.model.model import FlatModel

logger = logging.getLogger(__name__)

__all__ = [
    "EpsilonResult",
    "ErrorSearchResult",
    "GridEstimate",
    "certify_epsilon",
    "grid_estimate",
    "leaf_bound",
    "point_error",
    "search_error_counterexample",
]

# ------------------------------------------------------------------------------------------------
# Tolerances (each says which direction is safe)
# ------------------------------------------------------------------------------------------------
#: Relative margin between the largest rigorous leaf bound and the published epsilon. It covers
#: what the kernel computes differently (decimal weights read from JSON instead of the binary
#: doubles, rounding of a different evaluation order). Larger is safer (and looser).
EPSILON_MARGIN = 1e-6
#: Significant decimal digits of the published epsilon (rounded up). More keeps it tighter.
EPSILON_DIGITS = 6
#: Relative back-off of the published witness value below its rigorous lower bound (covers the
#: kernel's decimal weights). Larger is safer.
WITNESS_BACKOFF = 1e-12
#: A neuron whose floating-point pre-activation bounds lie within this (relative to the size of
#: the terms) of zero is treated as unstable in the Clarke enclosure, so that ours is never
#: tighter than the kernel's exact classification. Larger is safer (and looser).
CLARKE_STABLE_TOL = 1e-9
#: Relative margin of the floating-point steering: a box is kept as a leaf only if its float
#: bound times (1 + this) is below the threshold, so that the rigorous re-evaluation (which
#: differs by about 1e-7 relative) seldom needs a repair split. Larger costs a few more leaves.
STEER_MARGIN = 1e-6
#: arb precision (bits) of the rigorous leaf evaluation: the kernel's.
KERNEL_PREC = 64
#: Deepest bisection level per input. Boxes this thin that still fail are left as they are.
MAX_LEVEL = 50
#: Absolute and relative margins on a MILP-based box bound before a claimed epsilon counts as
#: verified: the MILP's dual bound and the tilted network's constants are floating-point values.
#: Larger is safer (fewer claims verified).
MILP_MARGIN_ABS = 1e-9
MILP_MARGIN_REL = 1e-7

Status = Literal["target_met", "budget_exhausted"]
SearchStatus = Literal["refuted", "verified", "inconclusive"]
Progress = Callable[[int, float, float], None]


# ------------------------------------------------------------------------------------------------
# Results
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class EpsilonResult:
    """A certified upper bound of :math:`\\sup_{Z_w} |\\varphi_u/u_s - N|` with its box tree and witness.

    Attributes
    ----------
    epsilon
        The certified bound as an exact decimal string (what a certificate states).
    epsilon_float
        ``float(epsilon)`` (for display; the string is the claim).
    lower
        Rigorous lower bound of the error at ``witness`` (a lower bound of the sup).
    witness
        The witness point in network-input order (its JSON decimals are the exact point evaluated).
    tree
        Pre-order bisection tree: a split dimension ``i`` (bisect at the midpoint along input ``i``,
        lower half first) or ``-1`` for a leaf; tiles the box ``[box_lower, box_upper]``.
    leaves
        Number of leaves.
    ratio
        ``epsilon / lower``.
    status
        ``'target_met'`` (``ratio <= target_ratio``) or ``'budget_exhausted'``.
    seconds
        Wall-clock time.
    worst_lower, worst_upper
        The leaf box whose bound is largest.
    worst_bound
        Its rigorous bound (rounded up to a double).
    box_lower, box_upper
        The tiled box as exact strings (decimal or ``p/q``), in network-input order.
    inputs
        Network input names.
    target_ratio
        The requested ratio.
    evaluations
        Boxes evaluated in floating point (steering) and rigorously.
    """

    epsilon: str
    epsilon_float: float
    lower: float
    witness: tuple[float, ...]
    tree: tuple[int, ...]
    leaves: int
    ratio: float
    status: Status
    seconds: float
    worst_lower: tuple[float, ...]
    worst_upper: tuple[float, ...]
    worst_bound: float
    box_lower: tuple[str, ...]
    box_upper: tuple[str, ...]
    inputs: tuple[str, ...]
    target_ratio: float
    evaluations: tuple[int, int] = (0, 0)

    @property
    def target_met(self) -> bool:
        return self.status == "target_met"

    def epsilon_lower(self) -> dict[str, Any]:
        """The certificate's ``epsilon_lower`` entry: ``{"value": lower, "point": witness}``."""
        return {"value": self.lower, "point": list(self.witness)}

    def to_dict(self) -> dict[str, Any]:
        return {
            "epsilon": self.epsilon,
            "epsilon_float": self.epsilon_float,
            "lower": self.lower,
            "witness": list(self.witness),
            "epsilon_lower": self.epsilon_lower(),
            "tree": list(self.tree),
            "leaves": self.leaves,
            "ratio": self.ratio,
            "status": self.status,
            "seconds": self.seconds,
            "worst_leaf": {"lower": list(self.worst_lower), "upper": list(self.worst_upper), "bound": self.worst_bound},
            "box": {"lower": list(self.box_lower), "upper": list(self.box_upper)},
            "inputs": list(self.inputs),
            "target_ratio": self.target_ratio,
            "evaluations": list(self.evaluations),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> EpsilonResult:
        w = d["worst_leaf"]
        return cls(
            epsilon=str(d["epsilon"]),
            epsilon_float=float(d["epsilon_float"]),
            lower=float(d["lower"]),
            witness=tuple(float(x) for x in d["witness"]),
            tree=tuple(int(x) for x in d["tree"]),
            leaves=int(d["leaves"]),
            ratio=float(d["ratio"]),
            status=d["status"],
            seconds=float(d["seconds"]),
            worst_lower=tuple(float(x) for x in w["lower"]),
            worst_upper=tuple(float(x) for x in w["upper"]),
            worst_bound=float(w["bound"]),
            box_lower=tuple(str(x) for x in d["box"]["lower"]),
            box_upper=tuple(str(x) for x in d["box"]["upper"]),
            inputs=tuple(str(x) for x in d["inputs"]),
            target_ratio=float(d["target_ratio"]),
            evaluations=tuple(int(x) for x in d.get("evaluations", (0, 0))),  # type: ignore[arg-type]
        )


@dataclass(frozen=True)
class ErrorSearchResult:
    """Outcome of :func:`search_error_counterexample`.

    Attributes
    ----------
    status
        ``'refuted'`` (``point`` is a re-evaluated counterexample), ``'verified'`` (every box of the
        partition has a relaxation bound at most the claim) or ``'inconclusive'``.
    point
        The counterexample (network-input order; its JSON decimals are the exact point evaluated),
        or the best point found, or None.
    error
        Rigorous lower bound of the error at ``point`` (None without a point).
    claimed
        The claim, as an exact string.
    upper
        Largest box bound of the partition (an upper bound of the sup when ``'verified'``), or None.
    boxes, milps
        Boxes of the final partition examined, MILPs solved.
    seconds
        Wall-clock time.
    reason
        One line explaining the status.
    """

    status: SearchStatus
    point: tuple[float, ...] | None
    error: float | None
    claimed: str
    upper: float | None
    boxes: int
    milps: int
    seconds: float
    reason: str = ""

    @property
    def verdict(self) -> Verdict:
        return Verdict(self.status)

    def to_dict(self) -> dict[str, Any]:
        return {
            "status": self.status,
            "point": None if self.point is None else list(self.point),
            "error": self.error,
            "claimed": self.claimed,
            "upper": self.upper,
            "boxes": self.boxes,
            "milps": self.milps,
            "seconds": self.seconds,
            "reason": self.reason,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ErrorSearchResult:
        pt = d.get("point")
        return cls(d["status"], None if pt is None else tuple(float(x) for x in pt), d.get("error"), str(d["claimed"]),
                   d.get("upper"), int(d.get("boxes", 0)), int(d.get("milps", 0)), float(d.get("seconds", 0.0)),
                   str(d.get("reason", "")))


@dataclass(frozen=True)
class GridEstimate:
    """The paper's estimate: the largest error on a uniform grid (a lower estimate of the sup).

    Attributes
    ----------
    value
        Largest sampled ``|phi_u/u_scale - N|`` (floating point).
    point
        Where it is attained.
    spacing
        The largest spacing between neighbouring grid points along any input.
    points
        Grid points per input.
    """

    value: float
    point: tuple[float, ...]
    spacing: float
    points: tuple[int, ...]

    @property
    def total(self) -> int:
        return int(np.prod(self.points))


# ------------------------------------------------------------------------------------------------
# Exact numbers
# ------------------------------------------------------------------------------------------------
def _exact(x: Any, where: str) -> Fraction:
    if isinstance(x, bool):
        raise InputError(f"{where}: expected a number, found {x!r}")
    if isinstance(x, Fraction):
        return x
    if isinstance(x, int):
        return Fraction(x)
    if isinstance(x, float):
        if not math.isfinite(x):
            raise InputError(f"{where}: expected a finite number, found {x!r}")
        return Fraction(x)
    if isinstance(x, (str, Decimal)):
        return exact_number(str(x), where)
    raise InputError(f"{where}: expected a number, found {type(x).__name__}")


def _round_decimal(q: Fraction, digits: int, *, up: bool) -> str:
    """q rounded up (or down) to ``digits`` significant decimals, as a plain decimal string."""
    if q == 0:
        return "0"
    with localcontext() as c:
        c.prec = 400
        d = Decimal(q.numerator) / Decimal(q.denominator)
        exact_d = Fraction(d) == q
        c.prec = digits
        c.rounding = ROUND_CEILING if up else ROUND_FLOOR
        r = +d
    if not exact_d:  # the 400-digit quotient was itself rounded: step once more outward
        rq = Fraction(r)
        if (up and rq < q) or (not up and rq > q):
            with localcontext() as c:
                c.prec = digits
                r = r.next_plus() if up else r.next_minus()
    s = format(r, "f")
    if "." in s:
        s = s.rstrip("0").rstrip(".")
    return s


def _arb_exact(x: arb) -> Fraction:
    """The exact value of the midpoint of an arb (use on ``lower()``/``upper()`` endpoints)."""
    m_, e_ = x.mid().man_exp()
    man, exp = int(m_), int(e_)
    return Fraction(man * 2**exp) if exp >= 0 else Fraction(man, 2**-exp)


def _q(x: Fraction) -> arb:
    return arb(fmpq(x.numerator, x.denominator))


def _fq(x: fmpq) -> Fraction:
    return Fraction(int(x.p), int(x.q))


def _float_up(q: Fraction) -> float:
    f = float(q)
    return f if Fraction(f) >= q else math.nextafter(f, math.inf)


def _float_down(q: Fraction) -> float:
    f = float(q)
    return f if Fraction(f) <= q else math.nextafter(f, -math.inf)


def _box(model: FlatModel, lower: Sequence[Any] | None, upper: Sequence[Any] | None) -> tuple[list[Fraction], list[Fraction]]:
    wl, wu = model.workspace_exact
    d = len(model.network_inputs)
    lo = list(wl) if lower is None else [_exact(x, f"lower[{i}]") for i, x in enumerate(lower)]
    hi = list(wu) if upper is None else [_exact(x, f"upper[{i}]") for i, x in enumerate(upper)]
    if len(lo) != d or len(hi) != d:
        raise DimensionError(f"lower, upper: expected {d} bounds each ({', '.join(model.network_inputs)}), found {len(lo)}, {len(hi)}")
    for i, (a, b) in enumerate(zip(lo, hi)):
        if not a < b:
            raise InputError(f"lower: must be below upper at {model.network_inputs[i]} ({float(a)} >= {float(b)})")
    return lo, hi


def _check_pair(model: FlatModel, net: ReluNetwork) -> None:
    if not isinstance(net, ReluNetwork):
        raise InputError(f"net: expected a ReluNetwork, found {type(net).__name__}")
    if tuple(net.inputs) != tuple(model.network_inputs):
        raise DimensionError(f"net.inputs: expected {list(model.network_inputs)} (the model's network inputs), found {list(net.inputs)}")


def _check_defined(model: FlatModel, lo: Sequence[Fraction], hi: Sequence[Fraction]) -> None:
    from verify.model.domain import check_defined_on

    try:
        check_defined_on(model, lo, hi)
    except DomainError as exc:
        raise DomainError(f"{model.source}: phi_u must be defined on the whole box where the error is bounded: {exc}") from None


# ------------------------------------------------------------------------------------------------
# The target as a program: vectorised float balls (steering) and arb (rigorous, the kernel's ops)
# ------------------------------------------------------------------------------------------------
class _Undefined(Exception):
    """The rigorous enclosure may be undefined on the box (a domain check of the kernel fails)."""


_MONO = {
    "sqrt": np.sqrt, "asin": np.arcsin, "acos": np.arccos, "atan": np.arctan, "exp": np.exp, "log": np.log,
}


class _Program:
    """phi_u compiled to straight-line code (shared subtrees once), evaluated with the derivative
    rules of the kernel's ``evaluate``: numpy ball arithmetic in doubles (midpoint, radius; an
    imitation of ``arb``, not rigorous) or ``arb`` (rigorous)."""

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
                elif tag in ("add", "sub"):
                    am, ar, agm, agr = vals[op[1]]
                    bm, br, bgm, bgr = vals[op[2]]
                    s = 1.0 if tag == "add" else -1.0
                    v = (am + s * bm, ar + br, agm + s * bgm, agr + bgr)
                elif tag == "mul":
                    am, ar, agm, agr = vals[op[1]]
                    bm, br, bgm, bgr = vals[op[2]]
                    m_, r_ = mul(am, ar, bm, br)
                    if grad:
                        x1m, x1r = mul(am[:, None], ar[:, None], bgm, bgr)
                        x2m, x2r = mul(bm[:, None], br[:, None], agm, agr)
                        v = (m_, r_, x1m + x2m, x1r + x2r)
                    else:
                        v = (m_, r_, ZG, ZG)
                elif tag == "div":
                    am, ar, agm, agr = vals[op[1]]
                    bm, br, bgm, bgr = vals[op[2]]
                    qm, qr = div(am, ar, bm, br)
                    if grad:
                        ym, yr = mul(qm[:, None], qr[:, None], bgm, bgr)
                        gm, gr = div(agm - ym, agr + yr, bm[:, None], br[:, None])
                        v = (qm, qr, gm, gr)
                    else:
                        v = (qm, qr, ZG, ZG)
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
        input). Raises :class:`_Undefined` where the kernel's domain checks would fail."""
        d = self.d
        zero = [arb(0)] * d
        vals: list[tuple[arb, list[arb]]] = []
        for op in self.ops:
            tag = op[0]
            if tag == "num":
                v: tuple[arb, list[arb]] = (_q(op[1]), zero)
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
                        raise _Undefined("a denominator may vanish")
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
                        raise _Undefined(f"{f}: cos may vanish")
                    val = a.sin() / c if f == "tan" else 1 / c
                    dv = 1 + val * val if f == "tan" else val * a.sin() / c
                elif f in ("asin", "acos"):
                    if not (a > -1 and a < 1):
                        raise _Undefined(f"{f}: argument may leave (-1, 1)")
                    s = (1 - a * a).sqrt()
                    val, dv = (a.asin(), 1 / s) if f == "asin" else (a.acos(), -1 / s)
                elif f == "atan":
                    val, dv = a.atan(), 1 / (1 + a * a)
                elif f == "sqrt":
                    if not a > 0:
                        raise _Undefined("sqrt: argument may reach 0")
                    val = a.sqrt()
                    dv = 1 / (2 * val)
                elif f == "exp":
                    val = a.exp()
                    dv = val
                elif f == "log":
                    if not a > 0:
                        raise _Undefined("log: argument may reach 0")
                    val, dv = a.log(), 1 / a
                else:  # pragma: no cover
                    raise ValueError(f"unknown function {f}")
                if not val.is_finite():
                    raise _Undefined(f"{f}: enclosure not finite")
                v = (val, [dv * x for x in ga] if grad else zero)
            vals.append(v)
        return vals[-1]


# ------------------------------------------------------------------------------------------------
# The evaluator of boxes
# ------------------------------------------------------------------------------------------------
class _Evaluator:
    """Mean-value enclosures of ``g = phi_u/u_scale - N`` over boxes, vectorised (float steering)
    and rigorous (arb, one box at a time)."""

    def __init__(self, model: FlatModel, net: ReluNetwork) -> None:
        self.model = model
        self.net = net
        self.d = net.n_inputs
        self.prog = _Program(model.phi_u_expr, model.network_inputs)
        self.us = model.u_scale_exact
        self.us_f = float(self.us)
        self.W = [np.asarray(w, dtype=float) for w in net.weights]
        self.b = [np.asarray(b, dtype=float) for b in net.biases]
        with ctx.workprec(KERNEL_PREC):
            self.Wa = [[[arb(float(x)) for x in row] for row in W] for W in self.W]
            self.ba = [[arb(float(x)) for x in b] for b in self.b]
            self.us_a = _q(self.us)
        self.half = arb(fmpq(1, 2), fmpq(1, 2))
        self._clarke_cache: dict[bytes, list[arb]] = {}

    # -- floats ----------------------------------------------------------------------------------
    def target_np(self, X: np.ndarray) -> np.ndarray:
        """phi_u/u_scale at rows X (NaN where undefined)."""
        v = self.prog.eval_np(np.atleast_2d(X), None)[0]
        return v / self.us_f

    def error_np(self, X: np.ndarray) -> np.ndarray:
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

    def bounds_np(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Float imitation of the kernel's leaf enclosure for boxes (N, d): (bound, |g(m)|, terms
        |dg_i| r_i of shape (N, d)). NaN bound where phi_u may be undefined."""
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
        return bound, gmid, terms

    # -- rigorous --------------------------------------------------------------------------------
    def clarke_patterns(self, lo: np.ndarray, hi: np.ndarray, tol: float = CLARKE_STABLE_TOL) -> np.ndarray:
        """Per box (rows of ``lo``, ``hi``) and hidden neuron: 1 proven active, 0 proven inactive,
        2 unstable, decided in floating point with a relative tolerance that makes every proven
        phase also proven by the kernel's exact bounds (a neuron near zero counts as unstable)."""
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
        with ctx.workprec(KERNEL_PREC):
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
        :class:`_Undefined` where the kernel's domain checks may fail."""
        with ctx.workprec(KERNEL_PREC):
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
                raise _Undefined("enclosure not finite")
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


def point_error(
    model: FlatModel,
    net: ReluNetwork,
    point: Sequence[Any],
    *,
    lower: Sequence[Any] | None = None,
    upper: Sequence[Any] | None = None,
) -> tuple[Fraction, tuple[Fraction, ...]]:
    """Rigorous lower bound of ``|phi_u/u_scale - N|`` at a point, and the exact point evaluated.

    A float coordinate is read as its shortest decimal (``repr``, what JSON writes), then clipped
    into the box (default: the workspace). The target is enclosed with ``arb``
    (:meth:`FlatModel.target_interval` at the point) and N is evaluated exactly
    (:meth:`ReluNetwork.forward_exact`); the result is the smallest ``|e|`` over the enclosure.
    """
    lo, hi = _box(model, lower, upper)
    if len(point) != len(lo):
        raise DimensionError(f"point: expected {len(lo)} coordinates, found {len(point)}")
    xq = []
    for i, v in enumerate(point):
        q = Fraction(repr(float(v))) if isinstance(v, (float, np.floating)) else _exact(v, f"point[{i}]")
        xq.append(min(max(q, lo[i]), hi[i]))
    t = model.target_interval(xq, xq)
    n = net.forward_exact(xq)
    tlo, thi = _arb_exact(t.lo), _arb_exact(t.hi)
    err = max(tlo - n, n - thi, Fraction(0))
    return err, tuple(xq)


def leaf_bound(model: FlatModel, net: ReluNetwork, lower: Sequence[Any], upper: Sequence[Any]) -> float:
    """The rigorous mean-value bound of ``|phi_u/u_scale - N|`` over one box (rounded up to a
    double); ``inf`` where phi_u may be undefined on the box."""
    _check_pair(model, net)
    lo = [_exact(x, f"lower[{i}]") for i, x in enumerate(lower)]
    hi = [_exact(x, f"upper[{i}]") for i, x in enumerate(upper)]
    try:
        ub = _Evaluator(model, net).leaf_bound_box(lo, hi)
    except _Undefined:
        return math.inf
    return _float_up(_arb_exact(ub.upper()))


# ------------------------------------------------------------------------------------------------
# Witness search (local maximisation)
# ------------------------------------------------------------------------------------------------
class _Witness:
    """The best rigorous witness so far."""

    def __init__(self, model: FlatModel, net: ReluNetwork, ev: _Evaluator, lo: list[Fraction], hi: list[Fraction]) -> None:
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


# ------------------------------------------------------------------------------------------------
# certify_epsilon
# ------------------------------------------------------------------------------------------------
def _check_positive(name: str, v: Any, *, integer: bool = False, allow_none: bool = False) -> Any:
    if v is None and allow_none:
        return None
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0
    if integer:
        ok = ok and isinstance(v, int)
    if not ok:
        raise InputError(f"{name}: expected a positive {'integer' if integer else 'number'}, found {v!r}")
    return v


class _Tree:
    """Bisection tree over dyadic sub-boxes of [lo0, hi0]; boxes are (level, index) per input."""

    def __init__(self, lo: list[Fraction], hi: list[Fraction]) -> None:
        self.lo0, self.hi0 = lo, hi
        self.w0 = [b - a for a, b in zip(lo, hi)]
        self.lo0f = np.array([float(x) for x in lo])
        self.w0f = np.array([float(x) for x in self.w0])
        self.lo0q = [fmpq(x.numerator, x.denominator) for x in lo]
        self.w0q = [fmpq(x.numerator, x.denominator) for x in self.w0]
        self.dim: list[int] = [-1]
        self.left: list[int] = [-1]

    def split(self, node: int, i: int) -> tuple[int, int]:
        left = len(self.dim)
        self.dim[node] = i
        self.left[node] = left
        self.dim += [-1, -1]
        self.left += [-1, -1]
        return left, left + 1

    def floats(self, lev: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        scale = np.ldexp(1.0, -lev)
        lo = self.lo0f + self.w0f * idx * scale
        hi = self.lo0f + self.w0f * (idx + 1) * scale
        return lo, hi

    def exact(self, lev: Sequence[int], idx: Sequence[int]) -> tuple[list[fmpq], list[fmpq]]:
        """Exact endpoints (flint ``fmpq``) of the box ``(lev, idx)``."""
        lo, hi = [], []
        for a, w, j, k in zip(self.lo0q, self.w0q, idx, lev):
            den = 1 << int(k)
            lo.append(a + w * fmpq(int(j), den))
            hi.append(a + w * fmpq(int(j) + 1, den))
        return lo, hi

    def preorder(self) -> list[int]:
        out: list[int] = []
        stack = [0]
        while stack:
            n = stack.pop()
            out.append(self.dim[n])
            if self.dim[n] >= 0:
                stack.append(self.left[n] + 1)
                stack.append(self.left[n])
        return out


def _children(lev: np.ndarray, idx: np.ndarray, dims: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(lev, idx) of the lower and upper halves of boxes split along ``dims``."""
    n = np.arange(lev.shape[0])
    lev2 = lev.copy()
    lev2[n, dims] += 1
    idx_lo = idx.copy()
    idx_lo[n, dims] *= 2
    idx_hi = idx_lo.copy()
    idx_hi[n, dims] += 1
    return lev2, idx_lo, lev2.copy(), idx_hi


def certify_epsilon(
    model: FlatModel,
    net: ReluNetwork,
    *,
    lower: Sequence[Any] | None = None,
    upper: Sequence[Any] | None = None,
    target_ratio: float = 1.01,
    max_leaves: int = 60000,
    time_limit: float = 120.0,
    seed: int = 0,
    progress: Progress | None = None,
) -> EpsilonResult:
    r"""A certified upper bound of :math:`\sup_{Z_w} |\varphi_u/u_s - N|` as a kernel box tree.

    Parameters
    ----------
    model
        The flat model (its target ``phi_u/u_scale`` and, by default, its workspace).
    net
        The network; its inputs must be the model's network inputs, in order.
    lower, upper
        The box to tile (default: the workspace ``model.workspace_exact``); exact numbers
        (floats are their binary value, strings their decimal).
    target_ratio
        Stop refining when ``epsilon / lower <= target_ratio`` (> 1).
    max_leaves
        Budget of leaves of the tree.
    time_limit
        Seconds for the refinement (the final rigorous pass over the leaves is not cut short).
    seed
        Seed of the witness sampling.
    progress
        Called as ``progress(leaves, upper, lower)`` after every refinement round.

    Returns
    -------
    EpsilonResult
        ``status='target_met'`` when the ratio was reached, else ``'budget_exhausted'`` (the bound
        is still certified, just looser).

    Raises
    ------
    DomainError
        If phi_u is (or cannot be proven) defined on the whole box.
    DimensionError, InputError
        Inputs that do not match the model, a malformed box or option.
    """
    t0 = time.perf_counter()
    _check_pair(model, net)
    if not (isinstance(target_ratio, (int, float)) and not isinstance(target_ratio, bool) and target_ratio > 1 and math.isfinite(target_ratio)):
        raise InputError(f"target_ratio: expected a finite number > 1, found {target_ratio!r}")
    _check_positive("max_leaves", max_leaves, integer=True)
    _check_positive("time_limit", time_limit)
    lo, hi = _box(model, lower, upper)
    _check_defined(model, lo, hi)
    ev = _Evaluator(model, net)
    d = ev.d
    rng = np.random.default_rng(seed)
    wit = _Witness(model, net, ev, lo, hi)
    wit.initial(rng)
    logger.debug("initial witness %.9g at %s (%.2fs)", wit.value_f, wit.point, time.perf_counter() - t0)

    # published epsilon <= U (1 + margin)(1 + 10^(1 - digits)): keep leaves below the threshold
    slack = (1.0 + EPSILON_MARGIN) * (1.0 + 10.0 ** (1 - EPSILON_DIGITS))

    def threshold() -> float:
        return wit.value_f * target_ratio / slack

    tree = _Tree(lo, hi)
    lev = np.zeros((1, d), dtype=np.int64)
    idx = np.zeros((1, d), dtype=np.int64)
    node = np.zeros(1, dtype=np.int64)
    done: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []  # (lev, idx, node, bound)
    n_float = 0
    budget_hit = False

    def evaluate(lev_: np.ndarray, idx_: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        flo, fhi = tree.floats(lev_, idx_)
        bnd, gmid, terms = ev.bounds_np(flo, fhi)
        bnd = np.where(np.isnan(bnd), np.inf, bnd)
        return bnd, gmid, terms

    bound, gmid, terms = evaluate(lev, idx)
    n_float += 1
    n_leaves = 1
    rounds = 0
    while True:
        T = threshold()
        over = bound * (1.0 + STEER_MARGIN) > T
        if not over.all():
            keep = ~over
            done.append((lev[keep], idx[keep], node[keep], bound[keep]))
            lev, idx, node, bound, gmid, terms = lev[over], idx[over], node[over], bound[over], gmid[over], terms[over]
        if progress is not None:
            top = max([float(bound.max()) if bound.size else 0.0] + [float(b[3].max()) for b in done if b[3].size])
            progress(n_leaves, top, wit.value_f)
        if bound.size == 0:
            break
        if time.perf_counter() - t0 > time_limit or n_leaves >= max_leaves:
            budget_hit = True
            break
        # split the worst boxes first, within the leaf budget
        room = max_leaves - n_leaves
        if bound.size > room:
            order = np.argsort(-bound)
            sel, rest = order[:room], order[room:]
            done.append((lev[rest], idx[rest], node[rest], bound[rest]))
            lev, idx, node, bound, terms = lev[sel], idx[sel], node[sel], bound[sel], terms[sel]
        # split dimension: the largest term |dg_i| r_i (any, for a box that may be undefined)
        t_ = np.where(np.isfinite(terms), terms, 0.0)
        t_ = np.where(lev >= MAX_LEVEL, -1.0, t_)
        widths = tree.w0f * np.ldexp(1.0, -lev)
        dims = np.where(np.isfinite(bound), np.argmax(t_, axis=1), np.argmax(np.where(lev >= MAX_LEVEL, -1.0, widths / tree.w0f), axis=1))
        dead = lev[np.arange(lev.shape[0]), dims] >= MAX_LEVEL
        if dead.any():
            done.append((lev[dead], idx[dead], node[dead], bound[dead]))
            lev, idx, node, bound, dims = lev[~dead], idx[~dead], node[~dead], bound[~dead], dims[~dead]
            if bound.size == 0:
                break
        lev_a, idx_a, lev_b, idx_b = _children(lev, idx, dims)
        kids = [tree.split(int(nd), int(i)) for nd, i in zip(node, dims)]
        node_a = np.array([k[0] for k in kids], dtype=np.int64)
        node_b = node_a + 1
        lev = np.vstack([lev_a, lev_b])
        idx = np.vstack([idx_a, idx_b])
        node = np.concatenate([node_a, node_b])
        bound, gmid, terms = evaluate(lev, idx)
        n_float += bound.size
        n_leaves += bound.size // 2
        rounds += 1
        # witnesses from the midpoints of the new boxes
        if gmid.size:
            g = np.where(np.isfinite(gmid), gmid, -1.0)
            k = int(np.argmax(g))
            if g[k] > wit.value_f:
                flo, fhi = tree.floats(lev[k:k + 1], idx[k:k + 1])
                m = ((flo + fhi) / 2)[0]
                if wit.offer(m):
                    wit.ascend(m[None, :], maxiter=30)
    if bound.size:
        done.append((lev, idx, node, bound))
    logger.debug("steering: %d rounds, %d leaves, %d float evaluations, witness %.9g (%.2fs)",
                 rounds, n_leaves, n_float, wit.value_f, time.perf_counter() - t0)

    # ---- rigorous pass over every leaf, with repair splits where the float steering was short
    all_lev = np.vstack([b[0] for b in done])
    all_idx = np.vstack([b[1] for b in done])
    all_node = np.concatenate([b[2] for b in done])
    all_bound = np.concatenate([b[3] for b in done])
    order = np.argsort(all_bound)  # the stack pops the worst first
    all_lev, all_idx, all_node = all_lev[order], all_idx[order], all_node[order]
    flo, fhi = tree.floats(all_lev, all_idx)
    patterns = ev.clarke_patterns(flo, fhi)
    T_q = Fraction(threshold())
    worst: tuple[Fraction, list[fmpq], list[fmpq]] | None = None
    n_rig = 0
    stack: list[tuple[list[int], list[int], int, bytes | None]] = [
        (all_lev[k].tolist(), all_idx[k].tolist(), int(all_node[k]), patterns[k].tobytes()) for k in range(all_node.size)
    ]
    while stack:
        lv, ix, nd, pat = stack.pop()
        if pat is None:
            flo, fhi = tree.floats(np.array([lv]), np.array([ix]))
            pat = ev.clarke_patterns(flo, fhi)[0].tobytes()
        blo, bhi = tree.exact(lv, ix)
        n_rig += 1
        try:
            ub_q: Fraction | None = _arb_exact(ev.leaf_bound_arb(blo, bhi, pat).upper())
        except _Undefined:
            ub_q = None
        if (ub_q is None or ub_q > T_q) and n_leaves < max_leaves and not budget_hit:
            lva = np.array(lv)
            if ub_q is not None:
                flo, fhi = tree.floats(lva[None, :], np.array([ix]))
                trm = ev.bounds_np(flo, fhi)[2][0]
                score = np.where(np.isfinite(trm), trm, 0.0)
            else:
                score = -lva.astype(float)  # the coarsest side
            score = np.where(lva >= MAX_LEVEL, -np.inf, score)
            if np.isfinite(score.max()):
                i = int(np.argmax(score))
                ka, kb = tree.split(nd, i)
                n_leaves += 1
                lv2 = list(lv)
                lv2[i] += 1
                ixa = list(ix)
                ixa[i] *= 2
                ixb = list(ixa)
                ixb[i] += 1
                stack.append((lv2, ixb, kb, None))
                stack.append((lv2, ixa, ka, None))
                continue
        if ub_q is None:
            mid = [float((p + q) / 2) for p, q in zip(blo, bhi)]
            raise DomainError(
                f"{model.source}: phi_u: its enclosure may be undefined on the box around "
                f"({', '.join(f'{n}={v:.9g}' for n, v in zip(model.network_inputs, mid))}) even after bisection"
            )
        if worst is None or ub_q > worst[0]:
            worst = (ub_q, blo, bhi)
    assert worst is not None
    U = worst[0]
    eps_str = _round_decimal(U * Fraction(1 + EPSILON_MARGIN), EPSILON_DIGITS, up=True)
    eps_q = Fraction(eps_str)
    lower_q = wit.value * (1 - Fraction(WITNESS_BACKOFF))
    lower_f = _float_down(lower_q) if lower_q > 0 else 0.0
    ratio = float(eps_q / Fraction(lower_f)) if lower_f > 0 else math.inf
    status: Status = "target_met" if ratio <= target_ratio else "budget_exhausted"
    seconds = time.perf_counter() - t0
    tree_list = tree.preorder()
    leaves = sum(1 for t in tree_list if t == -1)
    logger.info("epsilon %s (witness %.9g, ratio %.5f, %d leaves, %s, %.2fs)", eps_str, lower_f, ratio, leaves, status, seconds)
    return EpsilonResult(
        epsilon=eps_str,
        epsilon_float=float(eps_q),
        lower=lower_f,
        witness=wit.point,
        tree=tuple(tree_list),
        leaves=leaves,
        ratio=ratio,
        status=status,
        seconds=seconds,
        worst_lower=tuple(float(_fq(x)) for x in worst[1]),
        worst_upper=tuple(float(_fq(x)) for x in worst[2]),
        worst_bound=_float_up(U),
        box_lower=tuple(exact_str(x) for x in lo),
        box_upper=tuple(exact_str(x) for x in hi),
        inputs=tuple(model.network_inputs),
        target_ratio=float(target_ratio),
        evaluations=(n_float, n_rig),
    )


# ------------------------------------------------------------------------------------------------
# Counterexample search by MILP
# ------------------------------------------------------------------------------------------------
def _tilted_network(net: ReluNetwork, a: np.ndarray, sign: float, lo: np.ndarray, hi: np.ndarray) -> ReluNetwork:
    """A ReLU network computing ``sign * (N(x) - a'x)`` on the box: ``sign * N`` plus one
    pass-through neuron per hidden layer carrying ``-sign a'x + beta`` (pre-activation >= 1 on the
    box, hence always active), and ``-beta`` in the output bias."""
    c = -sign * np.asarray(a, dtype=float)
    beta = -float(np.sum(np.minimum(c * lo, c * hi))) + 1.0  # -min_box(c'x) + 1
    Ws, bs = [np.asarray(w, dtype=float) for w in net.weights], [np.asarray(b, dtype=float) for b in net.biases]
    L = len(Ws)
    out_w, out_b = [], []
    for k in range(L - 1):
        W, b = Ws[k], bs[k]
        if k == 0:
            W2 = np.vstack([W, c[None, :]])
            b2 = np.concatenate([b, [beta]])
        else:
            W2 = np.zeros((W.shape[0] + 1, W.shape[1] + 1))
            W2[:-1, :-1] = W
            W2[-1, -1] = 1.0
            b2 = np.concatenate([b, [0.0]])
        out_w.append(W2)
        out_b.append(b2)
    Wl, bl = Ws[-1], bs[-1]
    if L == 1:  # an affine network: no hidden layer to carry the pass-through
        out_w.append(sign * Wl + c[None, :])
        out_b.append(sign * bl)
    else:
        out_w.append(np.hstack([sign * Wl, [[1.0]]]))
        out_b.append(sign * bl - beta)
    return ReluNetwork(net.inputs, tuple(out_w), tuple(out_b))


class _Estimator:
    r"""Affine estimators of the target on a box with rigorous one-sided remainders.

    With :math:`h = x - m`, Taylor's theorem gives
    :math:`t(x) = t(m) + \nabla t(m)^\top h + \tfrac12 h^\top H(\xi) h`, so with float
    :math:`c_0 \approx t(m)`, :math:`a \approx \nabla t(m)` and :math:`\ell = c_0 + a^\top h`,

    .. math::
        -\rho_- \le t - \ell \le \rho_+, \quad
        \rho_\pm = \delta + \tfrac12 \Big( \sum_i \max(0, \pm H_{ii}) r_i^2 + \sum_{i \ne j} |H_{ij}| r_i r_j \Big),

    :math:`\delta = |t(m) - c_0| + \sum_i |\partial_i t(m) - a_i| r_i`, with interval enclosures of
    the Hessian over the box (each :math:`\rho_\pm` is also capped by the first-order bound
    :math:`|t(m) - c_0| + \sum_i \sup_B |\partial_i t - a_i| r_i`)."""

    def __init__(self, model: FlatModel) -> None:
        from verify.model import diff

        self.model = model
        names = model.network_inputs
        self.d = len(names)
        g = model.target_gradient_exprs
        self.hess = {(i, j): diff(g[i], names[j]) for i in range(self.d) for j in range(i, self.d)}

    def at(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, float, np.ndarray, float, float, np.ndarray]:
        """(m, c0, a, rho_minus, rho_plus, split scores) for the box ``[lo, hi]`` (floats, exact)."""
        from verify.model import eval_interval

        model, d = self.model, self.d
        m = (lo + hi) / 2
        c0 = float(model.target(m))
        a = np.asarray(model.target_gradient(m), dtype=float)
        mq = [Fraction(float(v)) for v in m]
        r = [max(Fraction(float(hi[i])) - mq[i], mq[i] - Fraction(float(lo[i]))) for i in range(d)]
        t = model.target_interval(mq, mq)
        c0q = Fraction(c0)
        dev0 = max(abs(_arb_exact(t.lo) - c0q), abs(_arb_exact(t.hi) - c0q))
        gpt = model.target_gradient_interval(mq, mq)
        gbox = model.target_gradient_interval([float(v) for v in lo], [float(v) for v in hi])
        dev1, first = dev0, dev0
        for i in range(d):
            ai = Fraction(float(a[i]))
            dev1 += max(abs(_arb_exact(gpt[i].lo) - ai), abs(_arb_exact(gpt[i].hi) - ai)) * r[i]
            first += max(abs(_arb_exact(gbox[i].lo) - ai), abs(_arb_exact(gbox[i].hi) - ai)) * r[i]
        box = model.input_box([float(v) for v in lo], [float(v) for v in hi])
        Hlo: dict[tuple[int, int], Fraction] = {}
        Hhi: dict[tuple[int, int], Fraction] = {}
        for (i, j), e in self.hess.items():
            I = eval_interval(e, box)
            Hlo[(i, j)], Hhi[(i, j)] = _arb_exact(I.lo), _arb_exact(I.hi)
        cross = Fraction(0)
        diag_minus, diag_plus = Fraction(0), Fraction(0)
        score = np.zeros(d)
        for (i, j) in self.hess:
            mag = max(abs(Hlo[(i, j)]), abs(Hhi[(i, j)]))
            if i == j:
                diag_minus += max(Fraction(0), -Hlo[(i, i)]) * r[i] * r[i]
                diag_plus += max(Fraction(0), Hhi[(i, i)]) * r[i] * r[i]
                score[i] += float(mag * r[i] * r[i])
            else:
                cross += 2 * mag * r[i] * r[j]
                score[i] += float(mag * r[i] * r[j])
                score[j] += float(mag * r[i] * r[j])
        rho_minus = min(dev1 + (diag_minus + cross) / 2, first)
        rho_plus = min(dev1 + (diag_plus + cross) / 2, first)
        return m, c0, a, _float_up(rho_minus), _float_up(rho_plus), score


@dataclass(order=True)
class _SearchBox:
    key: float
    seq: int
    lo: np.ndarray = dataclasses.field(compare=False)
    hi: np.ndarray = dataclasses.field(compare=False)


def search_error_counterexample(
    model: FlatModel,
    net: ReluNetwork,
    claimed: Any,
    *,
    lower: Sequence[Any] | None = None,
    upper: Sequence[Any] | None = None,
    time_limit: float = 60.0,
    max_boxes: int = 5000,
    presample: bool = True,
    seed: int = 0,
    progress: Progress | None = None,
) -> ErrorSearchResult:
    r"""Find a point where ``|phi_u/u_scale - N| > claimed``, or prove that none exists.

    MILP over the big-M network encoding with affine under/over-estimators of the target on the
    boxes of a partition (see the module docstring). On each box and for each sign, in order of
    cost: a sampled lower estimate of the relaxation bound (above the claim: bisect without a
    solve), the interval and LP bounds of the tilted network, then the MILP (gaps 0). Every
    candidate point is re-evaluated exactly before a refutation is reported.

    Parameters
    ----------
    model, net
        The model and its network (inputs in the model's order).
    claimed
        The claimed epsilon (exact number: decimal string, Fraction, int or float).
    lower, upper
        The box (default: the workspace).
    time_limit
        Seconds in all. Running out gives ``'inconclusive'``.
    max_boxes
        Budget of boxes examined.
    presample
        First try sampled points with local ascent (cheap refutations).
    seed
        Seed of the sampling.
    progress
        Called as ``progress(boxes, largest open bound, best error found)``.

    Returns
    -------
    ErrorSearchResult
        ``'verified'`` only when every box was closed by a bound (interval, LP or an optimal MILP)
        at most the claim minus the margins ``MILP_MARGIN_ABS``, ``MILP_MARGIN_REL``.
    """
    from verify.bounds.core import interval_bounds, lp_tightened_bounds
    from verify.encoding.extremes import network_extreme

    t0 = time.perf_counter()
    _check_pair(model, net)
    c_q = _exact(claimed, "claimed")
    if c_q < 0:
        raise InputError(f"claimed: expected a number >= 0, found {claimed!r}")
    _check_positive("time_limit", time_limit)
    _check_positive("max_boxes", max_boxes, integer=True)
    lo, hi = _box(model, lower, upper)
    _check_defined(model, lo, hi)
    claimed_str = exact_str(c_q)
    c_f = float(c_q)
    ev = _Evaluator(model, net)
    est = _Estimator(model)
    wit = _Witness(model, net, ev, lo, hi)
    counts = {"milps": 0, "lps": 0}
    d = ev.d
    corners = (np.arange(2**d)[:, None] >> np.arange(d)[None, :] & 1).astype(float) if d <= 10 else np.zeros((0, d))

    def elapsed() -> float:
        return time.perf_counter() - t0

    def result(status: SearchStatus, upper_: float | None, boxes: int, reason: str) -> ErrorSearchResult:
        pt = wit.point if wit.value > 0 else None
        err = _float_down(wit.value) if wit.value > 0 else None
        logger.info("error search (claim %s): %s, %s (%d MILPs, %d LP bounds)", claimed_str, status, reason,
                    counts["milps"], counts["lps"])
        return ErrorSearchResult(status, pt, err, claimed_str, upper_, boxes, counts["milps"], elapsed(), reason)

    def refuted() -> bool:
        return wit.value > c_q

    def margin(*terms: float) -> float:
        return MILP_MARGIN_ABS + MILP_MARGIN_REL * sum(abs(t) for t in terms)

    if presample:
        rng = np.random.default_rng(seed)
        wit.initial(rng, samples=4096, starts=4)
        if refuted():
            return result("refuted", None, 0, f"sampled point with error {float(wit.value):.9g} > {claimed_str}")

    # outward float box (contains the exact box)
    blo = np.array([_float_down(x) for x in lo])
    bhi = np.array([_float_up(x) for x in hi])
    heap: list[_SearchBox] = [_SearchBox(-math.inf, 0, blo, bhi)]
    seq = itertools.count(1)
    proven_upper = -math.inf
    boxes = 0
    unresolved = 0
    while heap:
        if elapsed() > time_limit:
            return result("inconclusive", None, boxes, f"time limit {time_limit:g}s reached with {len(heap)} open boxes")
        if boxes >= max_boxes:
            return result("inconclusive", None, boxes, f"box budget {max_boxes} reached with {len(heap)} open boxes")
        item = heapq.heappop(heap)
        blo_, bhi_ = item.lo, item.hi
        boxes += 1
        try:
            m, c0, a, rho_m, rho_p, score = est.at(blo_, bhi_)
        except DomainError as exc:
            raise DomainError(f"{model.source}: phi_u undefined near ({', '.join(f'{v:.9g}' for v in (blo_ + bhi_) / 2)}): {exc}") from None
        am = float(a @ m)
        # sampled points of the box: candidates, and a lower estimate of each side's bound
        P = np.vstack([m[None, :], blo_ + corners * (bhi_ - blo_)])
        NP = net.forward(P)
        tP = ev.target_np(P)
        errP = np.nan_to_num(np.abs(tP - NP), nan=-1.0)
        if errP.max() > c_f * (1 - 1e-9):
            for k in np.argsort(-errP)[:3]:
                wit.offer(P[k])
            if refuted():
                return result("refuted", None, boxes, f"a point of a box re-evaluates to error {float(wit.value):.9g} > {claimed_str}")
        ellP = c0 + (P - m) @ a
        box_ub = -math.inf
        closed = True
        cand: list[np.ndarray] = []
        for sign, rho in ((1.0, rho_m), (-1.0, rho_p)):
            shift = sign * (am - c0)
            est_lb = float(np.max(sign * (NP - ellP))) + rho
            if est_lb > c_f:  # this side cannot be closed on this box: bisect without solving
                closed = False
                box_ub = max(box_ub, est_lb)
                continue
            tnet = _tilted_network(net, a, sign, blo_, bhi_)
            ib = interval_bounds(tnet, blo_, bhi_)
            ub = ib.output_upper + shift + rho + margin(ib.output_upper, am, c0)
            if ub <= c_f:
                box_ub = max(box_ub, ub)
                continue
            rem = time_limit - elapsed()
            if rem <= 0:
                return result("inconclusive", None, boxes, f"time limit {time_limit:g}s reached")
            try:
                bnds = lp_tightened_bounds(tnet, blo_, bhi_, initial=ib)
                counts["lps"] += 1
                ub = bnds.output_upper + shift + rho + margin(bnds.output_upper, am, c0)
                if ub <= c_f:
                    box_ub = max(box_ub, ub)
                    continue
                rem = time_limit - elapsed()
                if rem <= 0:
                    return result("inconclusive", None, boxes, f"time limit {time_limit:g}s reached")
                ext, _ = network_extreme(tnet, bnds, sense="max", time_limit=max(rem, 1e-3))
            except SolverError as exc:  # a solver failure is not a verdict
                logger.warning("MILP failed on a box: %s", exc)
                closed = False
                unresolved += 1
                continue
            counts["milps"] += 1
            if ext.point is not None:
                cand.append(np.asarray(ext.point, dtype=float))
            if ext.status != "optimal" or ext.bound is None:
                closed = False
                unresolved += 1
                box_ub = max(box_ub, math.inf)
                continue
            top = ext.bound if ext.point_value is None else max(ext.bound, ext.point_value)
            ub = top + shift + rho + margin(top, am, c0, bnds.output_upper, bnds.output_lower)
            box_ub = max(box_ub, ub)
            if ub > c_f:
                closed = False
        for x in cand:
            if abs(float(ev.error_np(x[None, :])[0])) > c_f * (1 - 1e-9):
                wit.offer(x)
        if refuted():
            return result("refuted", None, boxes, f"MILP candidate re-evaluates to error {float(wit.value):.9g} > {claimed_str}")
        if closed:
            proven_upper = max(proven_upper, box_ub)
        else:
            if cand:
                wit.ascend(np.array(cand), maxiter=30)
                if refuted():
                    return result("refuted", None, boxes, f"local ascent from a MILP candidate reaches error {float(wit.value):.9g} > {claimed_str}")
            i = int(np.argmax(score)) if np.any(score > 0) else int(np.argmax(bhi_ - blo_))
            mid_i = (blo_[i] + bhi_[i]) / 2
            if not blo_[i] < mid_i < bhi_[i]:
                return result("inconclusive", None, boxes, "a box cannot be bisected further in floating point")
            lo2, hi2 = blo_.copy(), bhi_.copy()
            hi2[i] = mid_i
            lo2[i] = mid_i
            key = -box_ub
            heapq.heappush(heap, _SearchBox(key, next(seq), blo_.copy(), hi2))
            heapq.heappush(heap, _SearchBox(key, next(seq), lo2, bhi_.copy()))
        if progress is not None:
            top = -heap[0].key if heap else proven_upper
            progress(boxes, float(top), float(wit.value))
    if unresolved:
        return result("inconclusive", None, boxes, f"{unresolved} solves did not end optimal")
    return result("verified", proven_upper, boxes,
                  f"every box of the partition ({boxes} examined) has a relaxation bound <= {claimed_str} "
                  f"(largest {proven_upper:.9g})")


# ------------------------------------------------------------------------------------------------
# The paper's grid estimate (the direct baseline)
# ------------------------------------------------------------------------------------------------
def grid_estimate(
    model: FlatModel,
    net: ReluNetwork,
    points: int | Sequence[int],
    *,
    lower: Sequence[Any] | None = None,
    upper: Sequence[Any] | None = None,
    centred: bool = False,
    chunk: int = 250000,
) -> GridEstimate:
    """The largest error on a uniform tensor grid, as the paper estimates epsilon: a *lower*
    estimate of the sup, never a bound.

    Parameters
    ----------
    model, net
        The model and its network.
    points
        Grid points per input (one number for all, or one per input), at least 2.
    lower, upper
        The box (default: the workspace).
    centred
        False (default): ``points`` equally spaced points per input, endpoints included
        (``linspace``). True: the centres of ``points`` equal cells per input (no boundary point).
    chunk
        Points evaluated per batch (memory).
    """
    _check_pair(model, net)
    lo, hi = _box(model, lower, upper)
    d = len(lo)
    counts_in = [points] * d if isinstance(points, (int, np.integer)) else list(points)
    if len(counts_in) != d or any(isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < (1 if centred else 2) for n in counts_in):
        raise InputError(f"points: expected an integer >= {1 if centred else 2} or {d} of them, found {points!r}")
    ev = _Evaluator(model, net)
    axes = []
    for (a, b), n in zip(zip(lo, hi), counts_in):
        fa, fb = float(a), float(b)
        if centred:
            axes.append(fa + (np.arange(int(n)) + 0.5) * (fb - fa) / int(n))
        else:
            axes.append(np.linspace(fa, fb, int(n)))
    counts = tuple(len(x) for x in axes)
    total = int(np.prod(counts))
    best, best_pt = -1.0, axes and np.array([ax[0] for ax in axes])
    for start in range(0, total, chunk):
        flat = np.arange(start, min(total, start + chunk))
        ids = np.unravel_index(flat, counts)
        X = np.column_stack([ax[i] for ax, i in zip(axes, ids)])
        e = np.abs(ev.error_np(X))
        e = np.where(np.isfinite(e), e, -1.0)
        k = int(np.argmax(e))
        if e[k] > best:
            best, best_pt = float(e[k]), X[k]
    spacing = max(float(b - a) / (n if centred else n - 1) for (a, b), n in zip(zip(lo, hi), counts))
    return GridEstimate(best, tuple(float(v) for v in best_pt), spacing, counts)
