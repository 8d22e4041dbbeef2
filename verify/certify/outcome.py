"""What a certify run produces (:class:`CertifyOutcome`) and the kernel's decision on it
(:func:`kernel_check_verified`), shared by the single-input pipeline (:mod:`.pipeline`) and the
multi-input one (:mod:`.multi`)."""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from verify.certify.certificate import LEVEL_BACKOFF
from verify.errors import Verdict
from verify.parallel import DaskEngine, Engine

logger = logging.getLogger(__name__)

__all__ = ["BACKOFFS", "LEVEL_AGREEMENT_RTOL", "CertifyOutcome", "kernel_check_verified", "kernel_decides", "kernel_jobs"]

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


def kernel_jobs(engine: Engine | None) -> int:
    """Processes for the kernel check at the end of a run: a local cluster's workers (idle by
    then), else one. The kernel uses the standard library's pool, never Dask (``verify check --jobs``)."""
    if isinstance(engine, DaskEngine) and engine.local:
        return engine.workers
    return 1


def kernel_check_verified(cert: dict[str, Any], status: Verdict, reason: str | None,
                          drop_witness: Callable[[dict[str, Any], Exception], None], jobs: int = 1) -> tuple[Verdict, str | None]:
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

    Returns
    -------
    (Verdict, str or None)
        The status and reason after the kernel's check.
    """
    from verify.check import CheckFailure, check_certificate, load_exact

    if status != Verdict.VERIFIED:
        return status, reason
    try:
        check_certificate(load_exact(json.dumps(cert, sort_keys=True)), jobs=jobs)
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
                   drop_witness: Callable[[dict[str, Any], Exception], None], jobs: int = 1) -> tuple[Verdict, str | None]:
    """The last step of every certify run: a ``refuted`` certificate whose counterexample the kernel
    does not re-evaluate becomes inconclusive (and loses it); a ``verified`` one goes through
    :func:`kernel_check_verified`. ``cert`` is updated in place; returns the final status and reason."""
    from verify.check import CheckFailure, check_certificate, load_exact

    if status == Verdict.REFUTED:
        try:
            check_certificate(load_exact(json.dumps(cert, sort_keys=True)))
        except CheckFailure as exc:
            status, reason = Verdict.INCONCLUSIVE, f"a counterexample was reported but does not re-evaluate exactly: {exc}"
            cert["status"], cert["reason"] = status.value, reason
            cert.pop("counterexample", None)
    return kernel_check_verified(cert, status, reason, drop_witness, jobs)
