"""The one way to build a HiGHS instance through highspy, and the one map of its model statuses.

HiGHS prints a copyright banner on the C stdout the first time a ``highspy.Highs`` object of a
process is created, before any option can be set; that would corrupt ``--json`` output. The
banner is swallowed once per process (:func:`silence_banner`, file descriptor 1 pointed at
/dev/null for that one construction); every instance then comes from :func:`new_highs` with
``output_flag`` off. Pyomo's ``appsi_highs`` builds its own ``highspy.Highs``, so
:func:`verify.solvers.highs.solve_model` calls :func:`silence_banner` first as well.
"""

from __future__ import annotations

import os
import sys
import threading

try:  # highspy is a core dependency; the import is here so the error names it
    import highspy
except ImportError as exc:  # pragma: no cover
    raise ImportError("highspy is required: pip install highspy") from exc

__all__ = ["INF", "MODEL_STATUS", "model_status", "new_highs", "silence_banner"]

#: HiGHS's infinity (``+-INF`` marks a missing bound).
INF: float = highspy.kHighsInf

#: The status names of HiGHS model statuses. Only ``'optimal'`` means the value is proven (to the
#: tolerances given); anything not listed is ``'error'``.
MODEL_STATUS: dict[object, str] = {
    highspy.HighsModelStatus.kOptimal: "optimal",
    highspy.HighsModelStatus.kInfeasible: "infeasible",
    highspy.HighsModelStatus.kUnbounded: "unbounded",
    highspy.HighsModelStatus.kUnboundedOrInfeasible: "unbounded_or_infeasible",
    highspy.HighsModelStatus.kTimeLimit: "time_limit",
    highspy.HighsModelStatus.kIterationLimit: "iteration_limit",
}

_lock = threading.Lock()
_silenced = False


def model_status(status: object) -> str:
    """The status name of a ``highspy.HighsModelStatus`` (:data:`MODEL_STATUS`, else ``'error'``).

    Parameters
    ----------
    status
        A HiGHS model status, as returned by ``Highs.getModelStatus()``.

    Returns
    -------
    str
        ``'optimal'``, ``'infeasible'``, ``'unbounded'``, ``'unbounded_or_infeasible'``,
        ``'time_limit'``, ``'iteration_limit'`` or ``'error'``.
    """
    return MODEL_STATUS.get(status, "error")


def silence_banner() -> None:
    """Create the process's first ``highspy.Highs`` with stdout pointed at /dev/null (once).

    Later calls do nothing. Without a real stdout (embedded use) there is nothing to protect and
    the instance is created plainly.
    """
    global _silenced
    with _lock:
        if _silenced:
            return
        _silenced = True
        try:
            sys.stdout.flush()
            saved = os.dup(1)
        except (OSError, ValueError):  # no real stdout: nothing to protect
            highspy.Highs()
            return
        null = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(null, 1)
            highspy.Highs()
        finally:
            os.dup2(saved, 1)
            os.close(saved)
            os.close(null)


def new_highs() -> highspy.Highs:
    """A silent ``highspy.Highs`` instance (banner swallowed, ``output_flag`` off).

    No ``threads`` option is set: HiGHS keeps one global scheduler per process, and a run whose
    thread count differs from the one it was started with fails ("Not Set" status).

    Returns
    -------
    highspy.Highs
        A fresh, empty HiGHS instance.
    """
    silence_banner()
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    return h
