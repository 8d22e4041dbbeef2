"""What an audit found (:class:`AuditResult`): its ``--json`` object and its text summary."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from fractions import Fraction
from typing import TYPE_CHECKING, Any

from verify.errors import Verdict
from verify.numeric.exact import exact_number_fields

if TYPE_CHECKING:  # pragma: no cover
    from verify.audit.claim import ClaimOutcome
    from verify.audit.facts import NetworkFacts
    from verify.audit.level import LevelOutcome
    from verify.encoding.extremes import RangeResult
    from verify.epsilon import EpsilonResult
    from verify.model import FlatModel
    from verify.network import ReluNetwork

__all__ = ["AuditResult"]


def _witness(w: Mapping[str, Any] | None) -> dict[str, Any] | None:
    """A certificate's witness ``{"value": exact, "point": [exact, ...]}`` by the JSON rule."""
    if w is None:
        return None
    out: dict[str, Any] = {}
    out["value"], out["value_exact"] = exact_number_fields(w["value"])
    out["point"], out["point_exact"] = exact_number_fields(list(w["point"]))
    return out


def _plain(value: float) -> str:
    """A number as a reader writes it (up to 10 significant digits)."""
    return f"{float(value):.10g}"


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
        """The verdict on the claimed epsilon (None when no claim was given)."""
        return None if self.claim is None else self.claim.verdict

    @property
    def exit_code(self) -> int:
        """The exit code of ``verify audit``: 0 no claim or it holds, 1 it is false, 3 undecided."""
        return {None: 0, Verdict.VERIFIED: 0, Verdict.REFUTED: 1, Verdict.INCONCLUSIVE: 3}[self.verdict]

    def output_range_values(self) -> tuple[float, float]:
        """[min, max] of the network over the workspace: the MILP optima, each attained at its
        re-evaluated point (falling back to the proven bound when no point is available)."""
        mn, mx = self.output_range.minimum, self.output_range.maximum
        lo = mn.point_value if mn.point_value is not None else mn.bound
        hi = mx.point_value if mx.point_value is not None else mx.bound
        return float(lo), float(hi)  # type: ignore[arg-type]

    def to_dict(self) -> dict[str, Any]:
        """The audit (the ``verify audit --json`` object) as a JSON-serialisable dict.

        Numbers follow the command line's JSON rule (:mod:`verify.cli.app`): every numeric field is
        a JSON number, and the exact ones (workspace bounds, epsilon, the claim, the certified
        level and its witness) carry their exact spelling beside them as ``<key>_exact``. The box-tree
        ``proof`` of a claim is certificate data and keeps the certificate format's spelling.

        Returns
        -------
        dict
            Plain lists, numbers and strings (the ``--json`` form).
        """
        lo, hi = self.output_range_values()
        rng = self.output_range
        ws_lower, ws_lower_exact = exact_number_fields(list(self.workspace[0]))
        ws_upper, ws_upper_exact = exact_number_fields(list(self.workspace[1]))
        d: dict[str, Any] = {
            "network": self.network_path,
            "format": self.format,
            "input_names_from": self.names_from,
            "model": self.model,
            "config": self.config,
            "inputs": list(self.inputs),
            "layers": list(self.layer_sizes),
            "workspace": {"lower": ws_lower, "upper": ws_upper},
            "workspace_exact": {"lower": ws_lower_exact, "upper": ws_upper_exact},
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
            d["claimed_epsilon"], d["claimed_epsilon_exact"] = exact_number_fields(self.claim.claimed)
            d["claim"] = {Verdict.VERIFIED: "holds", Verdict.REFUTED: "false", Verdict.INCONCLUSIVE: "undecided"}[self.claim.verdict]
            d["reason"] = self.claim.reason
            if self.claim.counterexample is not None:
                d["counterexample"] = dict(self.claim.counterexample)
            if self.claim.proof is not None:
                d["proof"] = dict(self.claim.proof)
        if self.level is not None:
            lv = self.level.to_dict()
            lv["level_upper"] = _witness(self.level.level_upper)
            d["level"] = lv
            d["certified_level"] = self.level.level
            d["certified_level_exact"] = self.level.level_exact
            d["tightness_ratio"] = self.level.tightness_ratio
        return d

    def lines(self) -> list[str]:
        """A human-readable summary (the ``verify audit`` text output).

        Returns
        -------
        list of str
            One line per fact, numbers written as a reader writes them (no Python reprs).
        """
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
                at = ", ".join(f"{n} = {_plain(x)}" for n, x in zip(self.inputs, cx["point"]))
                out.append(f"counterexample: {at}: error {cx['error']:.9g} "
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
