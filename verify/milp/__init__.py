"""MILP encodings and solver wrappers: the only place in the toolkit that imports Pyomo or highspy.

* :mod:`.encoding` -- the big-M encoding of a ReLU network as a Pyomo block.
* :mod:`.highs` -- HiGHS wrappers returning plain frozen results (gap 0, statuses read from the
  termination condition), and a direct-highspy LP for many small LPs.
* :mod:`.extremes` -- exact output range and per-neuron MILP bounds.
* :mod:`.qp` -- convex QPs/LPs with highspy directly (no Pyomo), for the many small problems of
  the level computation and the proofs.

Names are loaded lazily (PEP 562): importing :mod:`verify.milp.qp` must not pay for Pyomo's
import (about 1-3 s), which only the MILP paths need.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "FORMULATIONS": "encoding",
    "NetworkBlock": "encoding",
    "add_network_block": "encoding",
    "add_partial_block": "encoding",
    "ExtremeResult": "extremes",
    "RangeResult": "extremes",
    "best_sample": "extremes",
    "network_extreme": "extremes",
    "neuron_extreme": "extremes",
    "output_range": "extremes",
    "STATUSES": "highs",
    "HighsLP": "highs",
    "LPResult": "highs",
    "SolveResult": "highs",
    "solve_model": "highs",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
