"""What a certify run produces (:class:`CertifyOutcome`) and the kernel's decision on it
(:func:`kernel_check_verified`), shared by the single-input pipeline (:mod:`.pipeline`) and the
multi-input one (:mod:`.multi`)."""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from verify.certify.certificate import LEVEL_BACKOFF
from verify.errors import InputError, Verdict
from verify.numeric.defaults import SECOND_PASS_ERROR_BOXES, SECOND_PASS_ERROR_NODES, SECOND_PASS_ERROR_SECONDS
from verify.parallel import DaskEngine, Engine

if TYPE_CHECKING:  # pragma: no cover
    from verify.model import FlatModel
    from verify.network import ReluNetwork

logger = logging.getLogger(__name__)

__all__ = ["BACKOFFS", "check_network_inputs", "second_pass", "epsilon_progress", "kernel_progress", "LEVEL_AGREEMENT_RTOL", "CertifyOutcome", "StageLines", "check_trained_for", "kernel_check_verified",
           "kernel_decides", "kernel_jobs"]

#: Relative disagreement between the two level methods above which the run is inconclusive.
LEVEL_AGREEMENT_RTOL = 1e-6
#: Back-offs tried in turn for the certified level (the first is certificate.LEVEL_BACKOFF).
BACKOFFS = (LEVEL_BACKOFF, 1e-6, 1e-5, 1e-4)


@dataclass(frozen=True)
class CertifyOutcome:
    """What a certify run produced.

    Attributes
    ----------
    certificate
        The certificate (contracts section 3), as it is written.
    status
        The trusted kernel's verdict on it (VERIFIED only if the kernel accepts the exact JSON).
    lines
        A human-readable account of the run, one line per stage.
    timings
        Seconds per stage.
    """

    certificate: dict[str, Any]
    status: Verdict
    lines: tuple[str, ...]
    timings: dict[str, float] = field(default_factory=dict)


class StageLines(list):  # type: ignore[type-arg]
    """The account of a run, one line per stage: a list of str that also hands each line, as it is
    appended, to ``on_line`` (the CLI streams them; a library caller may log them).

    Parameters
    ----------
    on_line : callable(str) -> None, optional
        Called with every appended line, after it is stored.
    """

    def __init__(self, on_line: Callable[[str], None] | None = None) -> None:
        super().__init__()
        self.on_line = on_line

    def append(self, line: str) -> None:
        """Store ``line`` and pass it to ``on_line`` (if any).

        Parameters
        ----------
        line : str
            One stage line.
        """
        super().append(line)
        if self.on_line is not None:
            self.on_line(line)


def stage_lines(lines: list[str] | None, on_line: Callable[[str], None] | None) -> list[str]:
    """``lines`` if given (a caller's list: lines are appended to it), else a new :class:`StageLines`
    that streams to ``on_line``."""
    if lines is not None:
        return lines
    return StageLines(on_line)


def check_network_inputs(model: FlatModel, net: ReluNetwork, label: str) -> None:
    """Refuse a network whose inputs are not the model's network inputs (names and order).

    Parameters
    ----------
    model : FlatModel
        The model being certified.
    net : ReluNetwork
        The network.
    label : str
        Where the network came from (its file, or ``"network"``): the start of the message.

    Raises
    ------
    InputError
        ``<label>.inputs: expected [...] (the model's network inputs), found [...]``.
    """
    if net.inputs != tuple(model.network_inputs):
        raise InputError(f"{label}.inputs: expected {list(model.network_inputs)} (the model's network inputs), "
                         f"found {list(net.inputs)}")


#: How the refusal of a network trained for another model ends, by caller.
MISMATCH_HINT_CLI = "pass --allow-model-mismatch to use it anyway"
MISMATCH_HINT_PYTHON = "pass allow_model_mismatch=True to use it anyway"


def check_trained_for(net: ReluNetwork, model: FlatModel, source: str, *, allow: bool = False,
                      hint: str = MISMATCH_HINT_CLI) -> str | None:
    """Compare the model a network records it was trained for (its metadata ``model``) with the
    model being certified.

    A network without the field (ONNX or torch files from elsewhere, hand-written JSON) is accepted.
    A network trained for another model is refused unless ``allow``; then a warning is logged and
    the warning line is returned (the caller adds it to the run's lines).

    Parameters
    ----------
    net : ReluNetwork
        The network (``net.metadata.get("model")`` is the recorded model name).
    model : FlatModel
        The model being certified.
    source : str
        Where the network came from (its file, or ``"network"``): the start of the message.
    allow : bool
        Use a network trained for another model anyway (default False).
    hint : str
        The end of the refusal (how to override it: :data:`MISMATCH_HINT_CLI` or
        :data:`MISMATCH_HINT_PYTHON`).

    Returns
    -------
    str or None
        The warning line when a mismatch was allowed, else None.

    Raises
    ------
    InputError
        The network names another model (and ``allow`` is False), or its ``model`` field is not a
        string.
    """
    trained = net.metadata.get("model")
    if trained is None:
        return None
    if not isinstance(trained, str):
        raise InputError(f"{source}: model: expected the name of the model the network was trained for (a string), "
                         f"found {trained!r}")
    if trained == model.name:
        return None
    if not allow:
        raise InputError(f"{source}: model: trained for {trained!r}, certifying {model.name!r}; {hint}")
    line = f"warning: {source} was trained for {trained!r}; certifying {model.name!r} with it anyway (model mismatch allowed)"
    logger.warning("%s", line)
    return line


def kernel_jobs(engine: Engine | None) -> int:
    """Processes for the kernel check at the end of a run: a local cluster's as many workers, else
    one. The kernel uses the standard library's pool, never Dask (``verify check --jobs``).

    A local cluster is stopped first (:meth:`~verify.parallel.Engine.release`; it starts again if a
    later stage needs it): its client's threads would make the kernel's pool *spawn* its workers
    and pickle every leaf to them, where in a single-threaded process they fork and inherit the
    walked trees (:mod:`verify.check.pool`; measured a few per cent faster, docs/parallel.md)."""
    if isinstance(engine, DaskEngine) and engine.local:
        engine.release()
        return engine.workers
    return 1


def kernel_check_verified(cert: dict[str, Any], status: Verdict, reason: str | None,
                          drop_witness: Callable[[dict[str, Any], Exception], None], jobs: int = 1,
                          progress: Callable[[int, int], None] | None = None) -> tuple[Verdict, str | None]:
    """Let the trusted kernel decide a certificate that claims ``verified`` (any other status is returned as is).

    A rejected witness (link ``witnesses``) is informative only: ``drop_witness(cert, exc)`` removes it and
    the kernel checks again. Any other rejection makes the certificate inconclusive; ``cert["status"]`` and
    ``cert["reason"]`` are then updated in place.

    Parameters
    ----------
    cert
        The assembled certificate (modified in place).
    status, reason
        The status the pipeline reached and its reason.
    drop_witness
        Removes the rejected witness from ``cert`` (and says so in the log).
    jobs
        Processes of the kernel's check (same verdict for any number).
    progress
        ``progress(done_leaves, total_leaves)`` as the kernel checks the proof's leaves (display only).

    Returns
    -------
    (Verdict, str or None)
        The status and reason after the kernel's check.
    """
    from verify.check import CheckFailure, check_certificate, load_exact

    if status != Verdict.VERIFIED:
        return status, reason
    try:
        check_certificate(load_exact(json.dumps(cert, sort_keys=True)), jobs=jobs, progress=progress)
    except CheckFailure as exc:
        if exc.link == "witnesses":
            drop_witness(cert, exc)
            try:
                check_certificate(load_exact(json.dumps(cert, sort_keys=True)), jobs=jobs)
            except CheckFailure as exc2:
                status, reason = Verdict.INCONCLUSIVE, f"the checker rejects the certificate: {exc2}"
        else:
            status, reason = Verdict.INCONCLUSIVE, f"the checker rejects the certificate: {exc}"
    if status != Verdict.VERIFIED:
        cert["status"], cert["reason"] = status.value, reason
    return status, reason




def kernel_decides(cert: dict[str, Any], status: Verdict, reason: str | None,
                   drop_witness: Callable[[dict[str, Any], Exception], None], jobs: int = 1,
                   progress: Callable[[int, int], None] | None = None) -> tuple[Verdict, str | None]:
    """The last step of every certify run: a ``refuted`` certificate whose counterexample the kernel
    does not re-evaluate becomes inconclusive (and loses it); a ``verified`` one goes through
    :func:`kernel_check_verified`. ``cert`` is updated in place; returns the final status and reason.
    ``progress(done_leaves, total_leaves)`` follows the kernel's check (display only)."""
    from verify.check import CheckFailure, check_certificate, load_exact

    if status == Verdict.REFUTED:
        try:
            check_certificate(load_exact(json.dumps(cert, sort_keys=True)))
        except CheckFailure as exc:
            status, reason = Verdict.INCONCLUSIVE, f"a counterexample was reported but does not re-evaluate exactly: {exc}"
            cert["status"], cert["reason"] = status.value, reason
            cert.pop("counterexample", None)
    return kernel_check_verified(cert, status, reason, drop_witness, jobs, progress)


def epsilon_progress(progress: Callable[[str, float], None], stage: str,
                      target_ratio: float) -> Callable[[int, float, float], None]:
    """The error-bound tree's ``(leaves, upper, lower)`` callback as ``progress(stage, fraction)``,
    the fraction measured by :class:`~verify.epsilon.search.RatioProgress` (monotone; display only)."""
    from verify.epsilon.search import RatioProgress

    frac = RatioProgress(target_ratio)
    return lambda leaves, ub, lb: progress(stage, frac(leaves, ub, lb))


def kernel_progress(progress: Callable[[str, float], None]) -> Callable[[int, int], None]:
    """The kernel's ``(done_leaves, total_leaves)`` callback as ``progress("kernel check", fraction)``."""
    return lambda done, total: progress("kernel check", done / total if total else 1.0)


def second_pass(problem: Any, model: Any, net: Any, epsilon: float, level: str, *, time_limit: float | None,
                progress: Callable[[str, float], None] | None, timings: dict[str, float], lines: list[str],
                into: dict[str, Any], name: str | None = None) -> tuple[Any, Any]:
    """The second pass for one constraint: the MILP inclusion search at the certified level, then
    the MILP error search against the certified epsilon (opinions; the proof is the kernel's).

    Both run in this process. The error search stops at a budget of work (boxes and MILP nodes:
    :data:`~verify.numeric.defaults.SECOND_PASS_ERROR_BOXES`,
    :data:`~verify.numeric.defaults.SECOND_PASS_ERROR_NODES`), so that what the certificate records
    of it is the same on any machine; it used to stop at 20 s, and run beside the inclusion proof's
    pieces on a worker it reached that cap where an in-process run did not (15 s), which changed
    the certificate. The clock remains a guard (:data:`~verify.numeric.defaults.SECOND_PASS_ERROR_SECONDS`,
    or this constraint's share of ``--time-limit``).

    Parameters
    ----------
    problem : LevelProblem
        The constraint's level problem (network, bound, gain).
    model : FlatModel
        The model (for m > 1 inputs, the input's view).
    net : ReluNetwork
        The constraint's network.
    epsilon : float
        The certified epsilon (as a float).
    level : str
        The certified level's exact decimal.
    time_limit : float, optional
        This constraint's share of the run's time limit (None: the inclusion search has none, the
        error search's guard is :data:`~verify.numeric.defaults.SECOND_PASS_ERROR_SECONDS`).
    progress : callable(str, float) -> None, optional
        The pipeline's ``progress(stage, fraction)``.
    timings, lines, into
        Where the seconds (``second_pass_inclusion``, ``second_pass_epsilon``, with ``[name]``), the
        stage lines (prefixed ``name: ``) and the summaries (the same keys, without ``seconds``) go.
    name : str, optional
        The input's name for a model with several inputs.

    Returns
    -------
    tuple
        The inclusion search's and the error search's results.
    """
    import time

    from verify.epsilon import search_error_counterexample
    from verify.level.inclusion import search_inclusion_counterexample

    tag, key, say = ("", "", "") if name is None else (f", {name}", f"[{name}]", f"{name}: ")
    stage = f"second pass (inclusion search{tag})"
    t = time.perf_counter()
    search = search_inclusion_counterexample(problem, level, time_limit=time_limit, progress=None if progress is None
                                             else (lambda r, n: progress(stage, r / max(n, 1))))
    timings[f"second_pass_inclusion{key}"] = time.perf_counter() - t
    if progress is not None and search.status != "inconclusive":  # the search ran to its end
        progress(stage, 1.0)
    into["second_pass_inclusion"] = {k: v for k, v in search.to_dict().items() if k not in ("seconds",)}
    lines.append(f"{say}second pass (inclusion MILP search at the certified level): {search.status}")
    stage = f"second pass (error search{tag})"
    t = time.perf_counter()
    es = search_error_counterexample(model, net, epsilon,
                                     time_limit=SECOND_PASS_ERROR_SECONDS if time_limit is None else time_limit,
                                     max_boxes=SECOND_PASS_ERROR_BOXES, max_nodes=SECOND_PASS_ERROR_NODES,
                                     progress=None if progress is None else (
                                         lambda b, top, best: progress(stage, b / SECOND_PASS_ERROR_BOXES)))
    timings[f"second_pass_epsilon{key}"] = time.perf_counter() - t
    if progress is not None and es.status != "inconclusive":
        progress(stage, 1.0)
    sp = {k: v for k, v in es.to_dict().items() if k not in ("seconds",)}
    if es.status == "inconclusive" and "time limit" in es.reason:
        # stopped by the clock: the partial figures depend on the machine's speed; keep the
        # certificate byte-identical across runs by recording only what does not
        sp = {"status": es.status, "claimed": es.claimed, "reason": "time limit reached (partial figures not recorded: they depend on timing)"}
    into["second_pass_epsilon"] = sp
    lines.append(f"{say}second pass (MILP error search against the certified epsilon): {es.status}")
    return search, es
