"""The trade-off curve: how large a network does a model need?

For each width (and depth) a network is trained for the sup norm
(:func:`verify.training.train_for_sup`) and certified end to end (:func:`certify_model`); the
certified level is compared with the direct route's certified level on phi_u itself
(:func:`verify.certify.direct.certify_direct_model`, computed once per sweep: the reference, no
network involved). Every certificate is re-checked by the trusted kernel and timed. Results:
:class:`SweepResult` (a table, JSON, and a PNG of level ratio and certify time against width).
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

from verify.parallel import Engine, InProcess, Shared

logger = logging.getLogger(__name__)

__all__ = ["SweepResult", "SweepRow", "run_sweep"]


@dataclass(frozen=True)
class SweepRow:
    """One network of a sweep.

    Attributes
    ----------
    hidden
        Hidden widths.
    sampled_max_error
        Sampled max error of the trained (and refitted) network (a lower estimate of the sup).
    epsilon, epsilon_ratio
        Certified epsilon and its ratio to the witness.
    leaves
        Leaves of the error-bound tree.
    level, level_ratio
        Certified level and its ratio to the reference (the direct route's certified level).
    status
        The certificate's status (the kernel's verdict on it).
    regions
        Activation regions of the level stage.
    train_seconds, certify_seconds, check_seconds
        Wall-clock times (the check is the kernel on the certificate's text).
    network_file, certificate_file
        Where they were written (None without an output folder).
    """

    hidden: tuple[int, ...]
    sampled_max_error: float
    epsilon: str
    epsilon_ratio: float
    leaves: int
    level: str
    level_ratio: float | None
    status: str
    regions: int | None
    train_seconds: float
    certify_seconds: float
    check_seconds: float
    network_file: str | None = None
    certificate_file: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """The row as a JSON-ready dict."""
        return {**self.__dict__, "hidden": list(self.hidden)}


@dataclass(frozen=True)
class SweepResult:
    """A sweep: its rows and the reference level.

    Attributes
    ----------
    model, config, gain
        What was swept.
    reference_level
        The direct route's certified level (None when it was not computed).
    rows
        One per network, in the order trained.
    seconds
        Total wall-clock time.
    """

    model: str
    config: str | None
    gain: str
    reference_level: str | None
    rows: tuple[SweepRow, ...] = field(default_factory=tuple)
    seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """The sweep as a JSON-ready dict."""
        return {"model": self.model, "config": self.config, "gain": self.gain, "reference_level": self.reference_level,
                "rows": [r.to_dict() for r in self.rows], "seconds": self.seconds}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SweepResult:
        """The sweep written by :meth:`to_dict` (``sweep.json``)."""
        rows = tuple(SweepRow(**{**r, "hidden": tuple(int(h) for h in r["hidden"])}) for r in d["rows"])
        return cls(str(d["model"]), d.get("config"), str(d["gain"]), d.get("reference_level"), rows, float(d.get("seconds", 0.0)))

    def table(self) -> str:
        """A plain-text table, one line per network."""
        head = (f"{'network':>12} {'sampled err':>12} {'epsilon':>12} {'eps/wit':>8} {'leaves':>7} {'level':>14} "
                f"{'level/ref':>9} {'regions':>7} {'train s':>8} {'certify s':>9} {'check s':>8}  status")
        lines = [head, "-" * len(head)]
        for r in self.rows:
            shape = "-".join(map(str, r.hidden))
            ratio = f"{r.level_ratio:.4f}" if r.level_ratio is not None else "-"
            lines.append(f"{shape:>12} {r.sampled_max_error:12.4e} {r.epsilon:>12} {r.epsilon_ratio:8.4f} {r.leaves:7d} "
                         f"{r.level:>14} {ratio:>9} {r.regions if r.regions is not None else '-':>7} {r.train_seconds:8.1f} "
                         f"{r.certify_seconds:9.1f} {r.check_seconds:8.2f}  {r.status}")
        ref = self.reference_level if self.reference_level is not None else "not computed"
        lines.append(f"reference: the direct route's certified level on phi_u, {ref}")
        return "\n".join(lines)

    def plot(self, path: Path) -> None:
        """A PNG of the level ratio and the certify time against the width (one line per depth)."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, (a1, a2) = plt.subplots(1, 2, figsize=(9.0, 3.6))
        depths = sorted({len(r.hidden) for r in self.rows})
        for dep in depths:
            rows = [r for r in self.rows if len(r.hidden) == dep]
            w = [r.hidden[0] for r in rows]
            if all(r.level_ratio is not None for r in rows):
                a1.plot(w, [r.level_ratio for r in rows], "o-", label=f"{dep} hidden layer{'s' if dep > 1 else ''}")
            a2.plot(w, [r.certify_seconds for r in rows], "o-", label=f"{dep} hidden layer{'s' if dep > 1 else ''}")
        a1.set_xlabel("width")
        a1.set_ylabel("certified level / direct route's level")
        a1.set_xscale("log", base=2)
        a2.set_xlabel("width")
        a2.set_ylabel("verify certify seconds")
        a2.set_xscale("log", base=2)
        a2.set_yscale("log")
        ws = sorted({r.hidden[0] for r in self.rows})
        for a in (a1, a2):
            a.set_xticks(ws)
            a.set_xticklabels([str(w) for w in ws])
            a.minorticks_off()
            a.grid(True, alpha=0.3)
            if a.get_legend_handles_labels()[0]:  # no labelled line (e.g. no certified row): no empty legend
                a.legend(fontsize=8)
        fig.suptitle(f"{self.model}: how large a network? (gain {self.gain})", fontsize=10)
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)


@dataclass
class _SweepSetup:
    model_name: str
    config: str | None
    gain_name: str | None
    seed: int
    train_options: dict[str, Any]


@dataclass
class _Trained:
    """What one network of a sweep gives back from its task."""

    network: Any
    certificate: dict[str, Any]
    status: str
    sampled_max_error: float
    train_seconds: float
    certify_seconds: float
    check_seconds: float


def _sweep_one(S: _SweepSetup, hidden: tuple[int, ...]) -> _Trained:
    """Train, certify and re-check one network of a sweep (a task: any process)."""
    import tempfile

    from verify.certify.pipeline import certify_model
    from verify.check import check_certificate, load_exact
    from verify.gains.presets import load_model_and_gain
    from verify.network import save_network
    from verify.training import train_for_sup

    model, _ = load_model_and_gain(S.model_name, config=S.config, gain_name=S.gain_name)
    tn = train_for_sup(model, hidden, seed=S.seed, **S.train_options)
    with tempfile.TemporaryDirectory() as tmp:
        net_path = Path(tmp) / "network.json"
        save_network(tn.network, net_path)
        t = time.perf_counter()
        outcome = certify_model(S.model_name, config=S.config, gain_name=S.gain_name, network_path=str(net_path))
        t_cert = time.perf_counter() - t
    cert = outcome.certificate
    t = time.perf_counter()
    check_certificate(load_exact(json.dumps(cert, sort_keys=True)))
    t_check = time.perf_counter() - t
    return _Trained(tn.network, cert, outcome.status.value, tn.sampled_max_error, tn.seconds, t_cert, t_check)


def run_sweep(
    model_name: str,
    widths: Sequence[int],
    *,
    depths: Sequence[int] = (1,),
    config: str | None = None,
    gain_name: str | None = None,
    seed: int = 0,
    train_options: dict[str, Any] | None = None,
    reference: bool = True,
    out_dir: Path | None = None,
    progress: Callable[[str], None] | None = None,
    engine: Engine | None = None,
) -> SweepResult:
    """Train and certify one network per (depth, width); see the module docstring.

    Parameters
    ----------
    model_name, config, gain_name
        As for ``verify certify``.
    widths, depths
        The hidden widths and numbers of hidden layers (every layer of a network has the width).
    seed
        Seed of every training.
    train_options
        Keyword arguments of :func:`verify.training.train_for_sup` (steps, restarts, refit).
    reference
        Compute the direct route's level (the reference of ``level_ratio``).
    out_dir
        Folder for the networks, certificates, ``sweep.json`` and ``sweep.png`` (None: nothing written).
    progress
        Called with one line per stage.
    engine
        Where the networks are trained and certified, one task per network (:mod:`verify.parallel`;
        default in process, one after the other). The networks and certificates are the same on
        any engine; the workers read the model by its name or folder path (a shared file system
        for a remote cluster).

    Returns
    -------
    SweepResult
        The rows, in the order (depth, width).
    """
    from verify.certify.certificate import write_certificate
    from verify.certify.direct import certify_direct_model
    from verify.errors import InputError
    from verify.gains.presets import load_model_and_gain
    from verify.network import save_network

    t0 = time.perf_counter()
    eng = engine if engine is not None else InProcess()
    say = progress or (lambda line: None)
    model, gain = load_model_and_gain(model_name, config=config, gain_name=gain_name)
    if model.m > 1:
        raise InputError(f"model: verify sweep trains one network, so it takes a single-input model; {model.name} has "
                         f"{model.m} inputs")
    ref_level: str | None = None
    if reference:
        direct = certify_direct_model(model_name, config=config, gain_name=gain_name, engine=eng)
        ref_level = direct.certificate["level"] if direct.status.value == "verified" else None
        say(f"reference (direct route on phi_u): level {ref_level}")
    import tempfile

    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
    scratch = tempfile.TemporaryDirectory() if out_dir is None else None  # networks certify reads from a file
    work = out_dir if out_dir is not None else Path(scratch.name)  # type: ignore[union-attr]
    shapes = [(int(width),) * int(depth) for depth in depths for width in widths]
    opts = dict(train_options or {})
    if not isinstance(eng, InProcess):
        opts["jobs"] = 1  # a worker process trains alone (Dask's workers cannot start processes)
    shared = Shared(_SweepSetup, model_name, config, gain_name, seed, opts)
    results = eng.map(_sweep_one, shared, shapes, progress=None if progress is None else (
        lambda done, total: say(f"{done} of {total} networks trained and certified")))
    rows: list[SweepRow] = []
    for hidden, r in zip(shapes, results):
        shape = "-".join(map(str, hidden))
        net_path = work / f"network_{shape}.json"
        save_network(r.network, net_path)
        cert = r.certificate
        cert_path = None
        if out_dir is not None:
            cert_path = out_dir / f"certificate_{shape}.json"
            write_certificate(cert, cert_path)
        summ = cert.get("summary", {})
        eps_c = summ.get("epsilon_certificate", {}) if isinstance(summ.get("epsilon_certificate"), dict) else {}
        level = str(cert["level"])
        ratio = float(Fraction(level) / Fraction(ref_level)) if ref_level is not None else None
        rows.append(SweepRow(
            hidden=hidden, sampled_max_error=r.sampled_max_error, epsilon=str(cert["epsilon"]),
            epsilon_ratio=float(eps_c.get("ratio", float("nan"))),
            leaves=int(eps_c.get("leaves", 0)), level=level, level_ratio=ratio,
            status=r.status, regions=summ.get("regions"), train_seconds=r.train_seconds,
            certify_seconds=r.certify_seconds, check_seconds=r.check_seconds,
            network_file=str(net_path) if out_dir is not None else None,
            certificate_file=str(cert_path) if cert_path is not None else None,
        ))
        say(f"network {shape}: sampled max error {r.sampled_max_error:.4g}, epsilon {cert['epsilon']}, "
            f"level {level}" + (f" ({ratio:.4f} of the reference)" if ratio is not None else "") + f", {r.status}")
    if scratch is not None:
        scratch.cleanup()
    res = SweepResult(model.name, model.config, gain.name, ref_level, tuple(rows), time.perf_counter() - t0)
    if out_dir is not None:
        (out_dir / "sweep.json").write_text(json.dumps(res.to_dict(), indent=1) + "\n")
        res.plot(out_dir / "sweep.png")
    return res
