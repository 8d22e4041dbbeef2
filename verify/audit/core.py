r"""Audit of a trained network against a model: ``verify audit NETWORK --model MODEL``.

For a network trained elsewhere (JSON, ONNX or torch file) and a model's phi_u and workspace
:math:`Z_w`, :func:`audit_network` reports

* that the network's inputs are the model's network inputs (names, order, count);
* the full-dimensional activation regions inside :math:`Z_w` (:func:`verify.regions.enumerate_regions`)
  and, from them, the stable neurons (active on every region, or inactive on every region: dead)
  and the exact Lipschitz constant with respect to the Euclidean norm of the inputs,
  :math:`L = \max_{\text{regions } R} \|\nabla N|_R\|_2` (a continuous piecewise-affine function on
  a convex set is Lipschitz with the largest gradient norm of its full-dimensional pieces);
* the exact output range :math:`[\min_{Z_w} N, \max_{Z_w} N]` by two MILPs with gap 0
  (:func:`verify.encoding.extremes.output_range`), cross-checked against the maximum of each region's affine
  piece over the region's vertices (an independent, solver-free computation);
* the certified error bound epsilon with its witness (:func:`verify.epsilon.core.certify_epsilon`);
* with ``claimed_epsilon``: a decision. The claim holds when the certified box tree proves a bound
  at most the claim (re-checked by the trusted kernel's epsilon link); it is false when a point of
  :math:`Z_w` has an error above it, re-evaluated rigorously (``arb`` for phi_u, exact rationals for
  the network) -- the witness first, then a refined tree, then the MILP counterexample search
  (:func:`verify.epsilon.core.search_error_counterexample`); otherwise it is undecided;
* with ``gain``: the largest certified level (the whole ``verify certify`` pipeline, kernel
  included) and the tightness ratio level / exact-constraint limit (ray casting on phi_u,
  :func:`verify.direct.core.ray_cast_limit`, an upper estimate of the limit: the ratio is a lower
  estimate of the true tightness).

Exit codes (contracts section 5): 0 no claim or the claim holds, 1 the claim is false (the JSON
has ``"counterexample": {"point", "error"}``), 2 bad input, 3 undecided within the budget.
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from verify.errors import InputError, Verdict

if TYPE_CHECKING:  # pragma: no cover
    from verify.epsilon.core import EpsilonResult
    from verify.gains.core import Gain
    from verify.encoding.extremes import RangeResult
    from verify.model import FlatModel
    from verify.network import ReluNetwork
    from verify.regions import Region

logger = logging.getLogger(__name__)

__all__ = [
    "AuditResult",
    "ClaimOutcome",
    "LevelOutcome",
    "NetworkFacts",
    "audit_network",
    "decide_claim",
    "error_bound_claim",
    "kernel_check_epsilon",
    "load_audited_network",
    "network_facts",
]

#: Relative disagreement allowed between the MILP output range and the vertex maximum over the
#: regions before the audit warns (both are exact up to floating point). A warning never changes
#: a verdict.
RANGE_AGREEMENT_RTOL = 1e-7
#: Default time budget (seconds) for deciding a claimed epsilon (refinement + MILP search).
CLAIM_TIME_LIMIT = 120.0
#: Leaf budget of the refined box tree when a claim lies between the witness and the bound.
CLAIM_MAX_LEAVES = 200_000

NETWORK_FORMATS = {".onnx": "onnx", ".pt": "torch", ".pth": "torch"}


def _ro(a: Any) -> np.ndarray:
    out = np.array(a, dtype=float, copy=True)
    out.setflags(write=False)
    return out


def _pattern_str(p: Sequence[bool]) -> str:
    return "".join("1" if s else "0" for s in p)


# ------------------------------------------------------------------------------------------------
# Network facts over a box (regions, stable neurons, Lipschitz constant, vertex range)
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class NetworkFacts:
    """Facts about a network over a box, from its full-dimensional activation regions.

    Attributes
    ----------
    regions
        Number of full-dimensional activation regions inside the box.
    patterns
        Their activation patterns (``"1"`` active), in enumeration order.
    hidden_sizes
        Widths of the hidden layers.
    stable_active, stable_inactive
        ``(layer, neuron)`` pairs active on every region / inactive on every region (dead).
    lipschitz
        :math:`\\max_R \\|c_R\\|_2` over the regions' affine pieces ``c_R x + c0_R``.
    lipschitz_region
        Index of a region attaining it; ``lipschitz_gradient`` its gradient.
    vertex_min, vertex_max
        Minimum and maximum of the network over the box, from the regions' vertices.
    vertex_min_point, vertex_max_point
        Where they are attained.
    seconds
        Enumeration and evaluation time.
    """

    regions: int
    patterns: tuple[str, ...]
    hidden_sizes: tuple[int, ...]
    stable_active: tuple[tuple[int, int], ...]
    stable_inactive: tuple[tuple[int, int], ...]
    lipschitz: float
    lipschitz_region: int
    lipschitz_gradient: np.ndarray
    vertex_min: float
    vertex_max: float
    vertex_min_point: np.ndarray
    vertex_max_point: np.ndarray
    seconds: float = 0.0

    def __post_init__(self) -> None:
        for name in ("lipschitz_gradient", "vertex_min_point", "vertex_max_point"):
            object.__setattr__(self, name, _ro(getattr(self, name)))

    @property
    def neurons(self) -> int:
        return int(sum(self.hidden_sizes))

    @property
    def stable_neurons(self) -> int:
        """Neurons whose phase never changes over the box (active everywhere or dead)."""
        return len(self.stable_active) + len(self.stable_inactive)

    def to_dict(self) -> dict[str, Any]:
        return {
            "regions": self.regions,
            "patterns": list(self.patterns),
            "hidden_sizes": list(self.hidden_sizes),
            "neurons": self.neurons,
            "stable_neurons": self.stable_neurons,
            "stable_active": [list(x) for x in self.stable_active],
            "stable_inactive": [list(x) for x in self.stable_inactive],
            "lipschitz": self.lipschitz,
            "lipschitz_region": self.lipschitz_region,
            "lipschitz_gradient": self.lipschitz_gradient.tolist(),
            "vertex_range": [self.vertex_min, self.vertex_max],
            "vertex_min_point": self.vertex_min_point.tolist(),
            "vertex_max_point": self.vertex_max_point.tolist(),
            "seconds": self.seconds,
        }


def network_facts(net: ReluNetwork, lower: Sequence[float] | np.ndarray, upper: Sequence[float] | np.ndarray,
                  *, regions: Sequence[Region] | None = None) -> NetworkFacts:
    """Regions, stable neurons, exact Lipschitz constant and vertex range of ``net`` over a box.

    A neuron is stable when its phase is the same on every full-dimensional region (a neuron whose
    pre-activation is identically zero on a region counts as inactive there, the contract's
    convention); the regions cover the box up to a set of measure zero, so this is exact.

    Raises
    ------
    InputError
        If the box has no full-dimensional region (an empty interior).
    """
    from verify.regions import enumerate_regions

    t0 = time.perf_counter()
    regs = list(enumerate_regions(net, lower, upper) if regions is None else regions)
    if not regs:
        raise InputError("workspace: the box has an empty interior (no full-dimensional region)")
    pats = np.array([r.pattern for r in regs], dtype=bool)
    sizes = net.hidden_sizes
    index = [(k, j) for k, w in enumerate(sizes) for j in range(w)]
    act = tuple(index[i] for i in np.flatnonzero(pats.all(axis=0))) if pats.size else ()
    dead = tuple(index[i] for i in np.flatnonzero(~pats.any(axis=0))) if pats.size else ()
    norms = np.array([float(np.linalg.norm(r.c)) for r in regs])
    k = int(np.argmax(norms))
    vmin, vmax = math.inf, -math.inf
    pmin = pmax = np.zeros(net.n_inputs)
    for r in regs:
        V = r.vertices
        vals = V @ r.c + r.c0
        i, j = int(np.argmin(vals)), int(np.argmax(vals))
        if vals[i] < vmin:
            vmin, pmin = float(vals[i]), V[i]
        if vals[j] > vmax:
            vmax, pmax = float(vals[j]), V[j]
    return NetworkFacts(
        regions=len(regs), patterns=tuple(_pattern_str(r.pattern) for r in regs), hidden_sizes=tuple(sizes),
        stable_active=act, stable_inactive=dead, lipschitz=float(norms[k]), lipschitz_region=k,
        lipschitz_gradient=regs[k].c, vertex_min=vmin, vertex_max=vmax, vertex_min_point=pmin,
        vertex_max_point=pmax, seconds=time.perf_counter() - t0,
    )


# ------------------------------------------------------------------------------------------------
# Loading the audited network
# ------------------------------------------------------------------------------------------------
def load_audited_network(path: str | Path, model: FlatModel, *, allow_pickle: bool = False) -> tuple[ReluNetwork, str, str]:
    """Load a network file and check it against the model's network inputs.

    Returns ``(network, format, names_from)`` where ``format`` is ``json``/``onnx``/``torch`` and
    ``names_from`` says where the input names came from (``"file"`` or ``"model"``, for formats
    whose file does not name its inputs).

    Raises
    ------
    InputError
        Unreadable file, or inputs that are not the model's (one line naming the field).
    """
    from verify.network import load_network

    p = Path(path)
    if p.is_dir():
        raise InputError(f"{p}: is a directory, not a network file")
    if not p.is_file():
        raise InputError(f"{p}: no such network file")
    fmt = NETWORK_FORMATS.get(p.suffix.lower(), "json")
    expected = list(model.network_inputs)
    names_from = "file"
    if fmt == "json":
        net = load_network(p)
    else:
        try:
            net = load_network(p, allow_pickle=allow_pickle)
        except InputError as exc:
            if "does not name its inputs" not in str(exc):
                raise
            names_from = "model"
            net = load_network(p, inputs=expected, allow_pickle=allow_pickle)
    if net.n_inputs != len(expected):
        raise InputError(f"{p}: inputs: the network takes {net.n_inputs} inputs ({', '.join(net.inputs)}), "
                         f"the model {model.name} has {len(expected)} network inputs ({', '.join(expected)})")
    if list(net.inputs) != expected:
        raise InputError(f"{p}: inputs: expected {expected} (the network inputs of model {model.name}, in order), "
                         f"found {list(net.inputs)}")
    return net, fmt, names_from


# ------------------------------------------------------------------------------------------------
# The kernel's epsilon link on a bare box tree
# ------------------------------------------------------------------------------------------------
def error_bound_claim(model: FlatModel, net: ReluNetwork, epsilon: str, tree: Sequence[int]) -> dict[str, Any]:
    """The error-bound claim document that :func:`verify.check.check_error_bound` checks:
    ``sup_{Z_w} |phi_u/u_scale - N| <= epsilon`` over the model's workspace, with its box tree
    (fields as in a certificate: the network and the system embedded, exact decimals)."""
    from verify.certify.certificate import NETWORK_CLAIM_KEYS, SYSTEM_INFORMATIONAL, exact_str

    lo, hi = model.workspace_exact
    full = net.to_dict()
    system = model.to_dict()
    return {  # only what the claim states: informational fields (training box, descriptions) left out
        "network": {k: full[k] for k in NETWORK_CLAIM_KEYS if k in full},
        "workspace": {"lower": [exact_str(v) for v in lo], "upper": [exact_str(v) for v in hi]},
        "system": {k: v for k, v in system.items() if k not in SYSTEM_INFORMATIONAL},
        "u_bar": exact_str(model.u_bar_exact),
        "u_scale": exact_str(model.u_scale_exact),
        "epsilon": epsilon,
        "epsilon_tree": list(tree),
    }


def kernel_check_epsilon(model: FlatModel, net: ReluNetwork, epsilon: str, tree: Sequence[int]) -> int:
    """Re-check ``sup_{Z_w} |phi_u/u_scale - N| <= epsilon`` with the trusted kernel
    (:func:`verify.check.check_error_bound`: exact rationals and ``arb``) on the box tree ``tree``
    over the model's workspace. The kernel reads the claim from its JSON text, exactly.

    Returns the number of leaves; raises :class:`verify.check.CheckFailure` if a leaf fails.
    """
    from verify.check import check_error_bound, load_exact

    return check_error_bound(load_exact(json.dumps(error_bound_claim(model, net, epsilon, tree)), "error-bound claim"))


# ------------------------------------------------------------------------------------------------
# Deciding a claimed epsilon
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ClaimOutcome:
    """The decision on a claimed epsilon.

    Attributes
    ----------
    verdict
        VERIFIED (the claim holds), REFUTED (a re-evaluated counterexample) or INCONCLUSIVE.
    claimed
        The claim as an exact string.
    counterexample
        ``{"point", "error", "error_float", "target", "network"}``: the point in network-input
        order inside the workspace, ``error`` a rigorous lower bound of the error there (rounded
        down to a double) and ``error_float`` the plain floating-point re-evaluation.
    proof
        How the claim was proven: ``{"kind": "box_tree", ...}``, re-checked by the kernel (a claim
        that only the floating-point MILP search supports is reported as inconclusive).
    reason
        One line.
    refined
        The refined epsilon result, when one was computed.
    """

    verdict: Verdict
    claimed: str
    counterexample: Mapping[str, Any] | None
    proof: Mapping[str, Any] | None
    reason: str
    refined: EpsilonResult | None = None
    seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "verdict": self.verdict.value,
            "claimed": self.claimed,
            "counterexample": None if self.counterexample is None else dict(self.counterexample),
            "proof": None if self.proof is None else dict(self.proof),
            "reason": self.reason,
            "seconds": self.seconds,
        }


def _float_down(q: Fraction) -> float:
    f = float(q)
    return f if Fraction(f) <= q else math.nextafter(f, -math.inf)


def _counterexample(model: FlatModel, net: ReluNetwork, point: Sequence[float], claimed: Fraction) -> dict[str, Any] | None:
    """Re-evaluate a candidate point: a counterexample dict if its rigorous error exceeds the claim."""
    from verify.epsilon.core import point_error

    err, xq = point_error(model, net, list(point))
    if err <= claimed:
        return None
    x = np.array([float(v) for v in xq])
    target = float(model.target(x[None, :])[0])
    out = float(net.forward(x))
    return {"point": x.tolist(), "error": _float_down(err), "error_float": abs(target - out),
            "target": target, "network": out, "inputs": list(net.inputs)}


def _tree_proof(model: FlatModel, net: ReluNetwork, eps: EpsilonResult, *, kernel: bool) -> dict[str, Any]:
    from verify.report.data import decode_box_tree

    lo, hi = model.workspace
    tree = decode_box_tree(list(eps.tree), lo, hi)
    proof: dict[str, Any] = {
        "kind": "box_tree",
        "epsilon": eps.epsilon,
        "inputs": list(eps.inputs),
        "box": {"lower": list(eps.box_lower), "upper": list(eps.box_upper)},
        "leaves": eps.leaves,
        "max_depth": tree.max_depth,
        "splits_per_input": dict(zip(eps.inputs, (int(s) for s in tree.splits))),
        "epsilon_tree": list(eps.tree),
        "kernel_checked": False,
    }
    if kernel:
        t = time.perf_counter()
        leaves = kernel_check_epsilon(model, net, eps.epsilon, eps.tree)
        proof["kernel_checked"] = True
        proof["kernel_seconds"] = time.perf_counter() - t
        proof["kernel_leaves"] = leaves
    return proof


def decide_claim(model: FlatModel, net: ReluNetwork, eps: EpsilonResult, claimed: Any, *,
                 time_limit: float = CLAIM_TIME_LIMIT, kernel: bool = True) -> ClaimOutcome:
    """Decide ``sup_{Z_w} |phi_u/u_scale - N| <= claimed`` from a certified ``eps`` (see the module
    docstring for the order of the attempts)."""
    from verify.certify.certificate import exact_str
    from verify.check import CheckFailure
    from verify.epsilon.core import certify_epsilon, search_error_counterexample

    t0 = time.perf_counter()
    c = _claim_value(claimed)
    c_str = exact_str(c)
    E = Fraction(eps.epsilon)

    def done(verdict: Verdict, reason: str, cx: Mapping[str, Any] | None = None, proof: Mapping[str, Any] | None = None,
             refined: EpsilonResult | None = None) -> ClaimOutcome:
        return ClaimOutcome(verdict, c_str, cx, proof, reason, refined, time.perf_counter() - t0)

    def proven(e: EpsilonResult, how: str) -> ClaimOutcome:
        try:
            proof = _tree_proof(model, net, e, kernel=kernel)
        except CheckFailure as exc:  # pragma: no cover - the producer and the kernel disagree
            return done(Verdict.INCONCLUSIVE, f"the kernel rejects the box tree of epsilon {e.epsilon}: {exc}")
        return done(Verdict.VERIFIED, f"{how}: the box tree ({e.leaves} boxes) proves epsilon <= {e.epsilon} <= {c_str}",
                    proof=proof, refined=None if e is eps else e)

    if c >= E:
        return proven(eps, "certified bound")
    if Fraction(eps.lower) > c:
        cx = _counterexample(model, net, eps.witness, c)
        if cx is not None:
            return done(Verdict.REFUTED, f"the witness has error {cx['error']:.9g} > {c_str}", cx)
    deadline = t0 + time_limit
    refined = None
    ratio = float(c) / eps.lower if eps.lower > 0 else math.inf
    if ratio > 1 + 1e-7:
        budget = max(1e-3, 0.5 * (deadline - time.perf_counter()))
        refined = certify_epsilon(model, net, target_ratio=min(ratio, 1e6), max_leaves=CLAIM_MAX_LEAVES,
                                  time_limit=budget)
        if Fraction(refined.epsilon) <= c:
            return proven(refined, "refined bound")
        if Fraction(refined.lower) > c:
            cx = _counterexample(model, net, refined.witness, c)
            if cx is not None:
                return done(Verdict.REFUTED, f"a refined witness has error {cx['error']:.9g} > {c_str}", cx,
                            refined=refined)
    best = eps if refined is None or Fraction(eps.epsilon) <= Fraction(refined.epsilon) else refined
    lower = max(eps.lower, refined.lower) if refined is not None else eps.lower
    remaining = deadline - time.perf_counter()
    if remaining <= 0:
        return done(Verdict.INCONCLUSIVE, f"time limit reached between the witness error {lower:.9g} and the certified "
                    f"bound {best.epsilon}", refined=refined)
    search = search_error_counterexample(model, net, c_str, time_limit=remaining)
    if search.status == "refuted" and search.point is not None:
        cx = _counterexample(model, net, search.point, c)
        if cx is not None:
            return done(Verdict.REFUTED, f"MILP search: error {cx['error']:.9g} > {c_str}", cx, refined=refined)
    if search.status == "verified":
        # the MILP search rests on floating-point solver bounds: a second opinion, not a proof, so
        # the claim stays undecided until a kernel-checkable box tree closes it
        return done(Verdict.INCONCLUSIVE, f"no counterexample: the MILP search bounds the error by {search.upper} "
                    f"<= {c_str} in floating point, but no kernel-checked box tree reached the claim within the budget",
                    refined=refined)
    return done(Verdict.INCONCLUSIVE, f"undecided: witness error {lower:.9g} <= claim {c_str} < certified bound "
                f"{best.epsilon}; MILP search: {search.reason or search.status}", refined=refined)


def _claim_value(claimed: Any) -> Fraction:
    where = "--claimed-epsilon"
    try:
        if isinstance(claimed, float):
            if not math.isfinite(claimed):
                raise ValueError
            c = Fraction(repr(claimed))
        else:
            c = Fraction(str(claimed).strip())
    except (ValueError, ZeroDivisionError):
        raise InputError(f"{where}: expected a finite number >= 0, found {claimed!r}") from None
    if c < 0:
        raise InputError(f"{where}: expected a finite number >= 0, found {claimed!r}")
    return c


# ------------------------------------------------------------------------------------------------
# The level for a gain
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LevelOutcome:
    """The certified level for a gain and its tightness.

    Attributes
    ----------
    gain
        Gain preset name.
    status
        The certificate's status (``verified``/``refuted``/``inconclusive``).
    level
        The certified level (None unless ``verified``); ``level_exact`` its decimal string.
    level_upper
        The certificate's upper bound with its witness point.
    active_piece
        Which piece attains the level (network bound or workspace face).
    exact_limit
        Ray-cast upper estimate of the largest level admissible for the exact constraint
        ``|phi_u(z, Kz)| <= u_bar`` (None if it could not be computed).
    tightness_ratio
        ``level / exact_limit``.
    certificate
        The full certificate (not serialised by :meth:`to_dict`).
    """

    gain: str
    status: str
    level: float | None
    level_exact: str | None
    level_upper: Mapping[str, Any] | None
    active_piece: Mapping[str, Any] | None
    exact_limit: float | None
    tightness_ratio: float | None
    reason: str | None
    certificate: Mapping[str, Any] = field(repr=False, default_factory=dict)
    seconds: float = 0.0
    ray: Any = field(repr=False, compare=False, default=None)

    def to_dict(self) -> dict[str, Any]:
        return {
            "gain": self.gain,
            "status": self.status,
            "level": self.level,
            "level_exact": self.level_exact,
            "level_upper": None if self.level_upper is None else dict(self.level_upper),
            "active_piece": None if self.active_piece is None else dict(self.active_piece),
            "exact_limit_ray_cast": self.exact_limit,
            "tightness_ratio": self.tightness_ratio,
            "reason": self.reason,
            "seconds": self.seconds,
        }


def _level_for_gain(model_arg: str | Path, config: str | None, gain_name: str, network_path: Path,
                    model: FlatModel) -> tuple[LevelOutcome, Gain]:
    from verify.direct.core import ray_cast_limit
    from verify.errors import VerifyError
    from verify.gains.core import load_gain
    from verify.certify.pipeline import certify_model

    t0 = time.perf_counter()
    gain = load_gain(model.folder, gain_name, model.A, model.B) if model.folder is not None else None
    if gain is None:
        raise InputError(f"--gain: the model {model.name} has no folder with gains.toml")
    outcome = certify_model(str(model_arg), config=config, gain_name=gain_name, network_path=str(network_path))
    cert = outcome.certificate
    status = outcome.status.value
    level = float(Fraction(cert["level"])) if status == "verified" else None
    limit = ratio = ray = None
    reason = cert.get("reason")
    try:
        ray = ray_cast_limit(model, gain)
        limit = ray.limit
        if level is not None and limit > 0:
            ratio = level / limit
    except VerifyError as exc:
        reason = (reason + "; " if reason else "") + f"ray cast: {str(exc).splitlines()[0]}"
    summary = cert.get("summary") or {}
    return LevelOutcome(gain=gain.name, status=status, level=level, level_exact=str(cert["level"]) if level is not None else None,
                        level_upper=cert.get("level_upper"), active_piece=summary.get("active_piece"),
                        exact_limit=limit, tightness_ratio=ratio, reason=reason, certificate=cert,
                        seconds=time.perf_counter() - t0, ray=ray), gain


# ------------------------------------------------------------------------------------------------
# The audit
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class AuditResult:
    """Everything :func:`audit_network` found; :meth:`to_dict` is the ``--json`` object."""

    network_path: str
    format: str
    names_from: str
    model: str
    config: str | None
    inputs: tuple[str, ...]
    layer_sizes: tuple[int, ...]
    workspace: tuple[tuple[str, ...], tuple[str, ...]]
    facts: NetworkFacts
    output_range: RangeResult
    epsilon: EpsilonResult
    claim: ClaimOutcome | None
    level: LevelOutcome | None
    warnings: tuple[str, ...]
    timings: Mapping[str, float]
    model_obj: FlatModel = field(repr=False, compare=False, default=None)  # type: ignore[assignment]
    network_obj: ReluNetwork = field(repr=False, compare=False, default=None)  # type: ignore[assignment]

    @property
    def verdict(self) -> Verdict | None:
        return None if self.claim is None else self.claim.verdict

    @property
    def exit_code(self) -> int:
        return {None: 0, Verdict.VERIFIED: 0, Verdict.REFUTED: 1, Verdict.INCONCLUSIVE: 3}[self.verdict]

    def output_range_values(self) -> tuple[float, float]:
        """[min, max] of the network over the workspace: the MILP optima, each attained at its
        re-evaluated point (falling back to the proven bound when no point is available)."""
        mn, mx = self.output_range.minimum, self.output_range.maximum
        lo = mn.point_value if mn.point_value is not None else mn.bound
        hi = mx.point_value if mx.point_value is not None else mx.bound
        return float(lo), float(hi)  # type: ignore[arg-type]

    def to_dict(self) -> dict[str, Any]:
        lo, hi = self.output_range_values()
        rng = self.output_range
        d: dict[str, Any] = {
            "network": self.network_path,
            "format": self.format,
            "input_names_from": self.names_from,
            "model": self.model,
            "config": self.config,
            "inputs": list(self.inputs),
            "layers": list(self.layer_sizes),
            "workspace": {"lower": list(self.workspace[0]), "upper": list(self.workspace[1])},
            "output_range": [lo, hi],
            "output_range_detail": {
                "status": rng.status,
                "proven_bounds": [rng.lower, rng.upper],
                "min_point": None if rng.minimum.point is None else rng.minimum.point.tolist(),
                "max_point": None if rng.maximum.point is None else rng.maximum.point.tolist(),
                "vertex_check": [self.facts.vertex_min, self.facts.vertex_max],
            },
            "regions": self.facts.regions,
            "lipschitz": self.facts.lipschitz,
            "lipschitz_detail": {"norm": "euclidean (inputs), exact: max over regions of the gradient's 2-norm",
                                 "region": self.facts.lipschitz_region,
                                 "pattern": self.facts.patterns[self.facts.lipschitz_region],
                                 "gradient": self.facts.lipschitz_gradient.tolist()},
            "neurons": self.facts.neurons,
            "stable_neurons": self.facts.stable_neurons,
            "stable_active": [list(x) for x in self.facts.stable_active],
            "dead_neurons": len(self.facts.stable_inactive),
            "stable_inactive": [list(x) for x in self.facts.stable_inactive],
            "epsilon": float(Fraction(self.epsilon.epsilon)),
            "epsilon_exact": self.epsilon.epsilon,
            "epsilon_lower": self.epsilon.epsilon_lower(),
            "epsilon_detail": {"leaves": self.epsilon.leaves, "ratio": self.epsilon.ratio, "status": self.epsilon.status,
                               "worst_leaf": {"lower": list(self.epsilon.worst_lower), "upper": list(self.epsilon.worst_upper),
                                              "bound": self.epsilon.worst_bound}},
            "verdict": None if self.verdict is None else self.verdict.value,
            "warnings": list(self.warnings),
            "timings": dict(self.timings),
        }
        if self.claim is not None:
            d["claimed_epsilon"] = self.claim.claimed
            d["claim"] = {Verdict.VERIFIED: "holds", Verdict.REFUTED: "false", Verdict.INCONCLUSIVE: "undecided"}[self.claim.verdict]
            d["reason"] = self.claim.reason
            if self.claim.counterexample is not None:
                d["counterexample"] = dict(self.claim.counterexample)
            if self.claim.proof is not None:
                d["proof"] = dict(self.claim.proof)
        if self.level is not None:
            d["level"] = self.level.to_dict()
            d["certified_level"] = self.level.level
            d["tightness_ratio"] = self.level.tightness_ratio
        return d

    def lines(self) -> list[str]:
        """A human-readable summary."""
        f = self.facts
        lo, hi = self.output_range_values()
        ws = ", ".join(f"{n} in [{a}, {b}]" for n, a, b in zip(self.inputs, *self.workspace))
        out = [
            f"network {self.network_path} ({self.format}): {'-'.join(map(str, self.layer_sizes))}, inputs "
            f"{', '.join(self.inputs)} (names from the {self.names_from}); model {self.model}"
            + (f" (config {self.config})" if self.config else ""),
            f"workspace: {ws}",
            (f"regions: {f.regions}; stable neurons: {f.stable_neurons} of {f.neurons} "
            f"({len(f.stable_active)} always active, {len(f.stable_inactive)} dead)"),
            (f"output range: [{lo:.10g}, {hi:.10g}] (MILP, {self.output_range.status}; vertex check "
            f"[{f.vertex_min:.10g}, {f.vertex_max:.10g}])"),
            (f"Lipschitz constant (2-norm, exact): {f.lipschitz:.10g} (region {f.lipschitz_region}, pattern "
            f"{f.patterns[f.lipschitz_region]})"),
            (f"epsilon certified <= {self.epsilon.epsilon} (witness {self.epsilon.lower:.9g} at "
            f"[{', '.join(f'{x:.6g}' for x in self.epsilon.witness)}], {self.epsilon.leaves} boxes)"),
        ]
        if self.claim is not None:
            word = {Verdict.VERIFIED: "HOLDS", Verdict.REFUTED: "FALSE", Verdict.INCONCLUSIVE: "UNDECIDED"}[self.claim.verdict]
            out.append(f"claimed epsilon {self.claim.claimed}: {word} ({self.claim.reason})")
            cx = self.claim.counterexample
            if cx is not None:
                out.append(f"counterexample: {dict(zip(self.inputs, cx['point']))}, error {cx['error']:.9g} "
                           f"(target {cx['target']:.9g}, network {cx['network']:.9g})")
        if self.level is not None:
            lv = self.level
            lev = f"{lv.level_exact}" if lv.level is not None else f"none ({lv.status}: {lv.reason})"
            out.append(f"gain {lv.gain}: certified level {lev}; exact-constraint limit (ray cast) "
                       f"{'n/a' if lv.exact_limit is None else f'{lv.exact_limit:.6g}'}; tightness ratio "
                       f"{'n/a' if lv.tightness_ratio is None else f'{lv.tightness_ratio:.4f}'}")
        for w in self.warnings:
            out.append(f"warning: {w}")
        return out


def audit_network(network_path: str | Path, model_arg: str | Path, *, config: str | None = None,
                  claimed_epsilon: Any = None, gain: str | None = None,
                  time_limit: float = CLAIM_TIME_LIMIT, kernel: bool = True, allow_pickle: bool = False) -> AuditResult:
    """Audit a network file against a model (see the module docstring).

    Parameters
    ----------
    network_path
        JSON, ONNX (``.onnx``) or torch (``.pt``/``.pth``) network file.
    model_arg
        A shipped model name or a model folder.
    config
        The model's named configuration (its workspace is used).
    claimed_epsilon
        A claimed error bound to decide (exact number or decimal string), or None.
    gain
        A gain preset of the model: adds the certified level and its tightness ratio.
    time_limit
        Seconds for deciding the claim.
    kernel
        Re-check a box-tree proof of the claim with the trusted kernel.
    allow_pickle
        Admit a torch file holding a pickled module (loading it runs code from the file).

    Raises
    ------
    InputError, IllPosedError
        Bad files, inputs inconsistent with the model, phi_u undefined on the workspace, a bad claim.
    """
    from verify.epsilon.core import certify_epsilon
    from verify.encoding.extremes import output_range
    from verify.model import load_model

    if not (isinstance(time_limit, (int, float)) and math.isfinite(time_limit) and time_limit > 0):
        raise InputError(f"--time-limit: expected a positive number of seconds, found {time_limit!r}")
    if claimed_epsilon is not None:
        _claim_value(claimed_epsilon)  # bad input fails before any work
    timings: dict[str, float] = {}
    warnings: list[str] = []
    t = time.perf_counter()
    model = load_model(model_arg, config=config)
    net, fmt, names_from = load_audited_network(network_path, model, allow_pickle=allow_pickle)
    timings["load"] = time.perf_counter() - t
    lo, hi = model.workspace
    box = net.input_box
    if box is not None and (np.any(box[0] > lo) or np.any(box[1] < hi)):
        warnings.append(f"the network's own input box [{box[0].tolist()}, {box[1].tolist()}] does not contain the "
                        f"model's workspace: it was trained on a smaller box")
    t = time.perf_counter()
    facts = network_facts(net, lo, hi)
    timings["regions"] = time.perf_counter() - t
    t = time.perf_counter()
    rng = output_range(net, lo, hi)
    timings["output_range"] = time.perf_counter() - t
    if rng.status != "optimal":
        warnings.append(f"output range: MILP status {rng.status} (the bounds stay valid)")
    for mine, ref, what in ((rng.minimum.point_value, facts.vertex_min, "minimum"),
                            (rng.maximum.point_value, facts.vertex_max, "maximum")):
        if mine is not None and abs(mine - ref) > RANGE_AGREEMENT_RTOL * max(1.0, abs(ref)):
            warnings.append(f"output range: the MILP {what} {mine:.12g} and the vertex {what} {ref:.12g} disagree")
    t = time.perf_counter()
    eps = certify_epsilon(model, net)
    timings["epsilon"] = time.perf_counter() - t
    claim = None
    if claimed_epsilon is not None:
        t = time.perf_counter()
        claim = decide_claim(model, net, eps, claimed_epsilon, time_limit=time_limit, kernel=kernel)
        timings["claim"] = time.perf_counter() - t
    level = None
    if gain is not None:
        t = time.perf_counter()
        level, _ = _level_for_gain(model_arg, config, gain, Path(network_path), model)
        timings["level"] = time.perf_counter() - t
    lo_e, hi_e = model.workspace_exact
    from verify.certify.certificate import exact_str

    return AuditResult(
        network_path=str(network_path), format=fmt, names_from=names_from, model=model.name, config=model.config,
        inputs=net.inputs, layer_sizes=net.layer_sizes,
        workspace=(tuple(exact_str(v) for v in lo_e), tuple(exact_str(v) for v in hi_e)),
        facts=facts, output_range=rng, epsilon=eps, claim=claim, level=level, warnings=tuple(warnings),
        timings=timings, model_obj=model, network_obj=net,
    )
