"""MILP encodings and solver wrappers: the only place in the toolkit that imports Pyomo or highspy.

* :mod:`.encoding` -- the big-M encoding of a ReLU network as a Pyomo block.
* :mod:`.highs` -- HiGHS wrappers returning plain frozen results (gap 0, statuses read from the
  termination condition), and a direct-highspy LP for many small LPs.
* :mod:`.extremes` -- exact output range and per-neuron MILP bounds.
"""

from .encoding import FORMULATIONS, NetworkBlock, add_network_block, add_partial_block
from .extremes import (
    ExtremeResult,
    RangeResult,
    best_sample,
    network_extreme,
    neuron_extreme,
    output_range,
)
from .highs import STATUSES, HighsLP, LPResult, SolveResult, solve_model

__all__ = [
    "FORMULATIONS",
    "STATUSES",
    "ExtremeResult",
    "HighsLP",
    "LPResult",
    "NetworkBlock",
    "RangeResult",
    "SolveResult",
    "add_network_block",
    "add_partial_block",
    "best_sample",
    "network_extreme",
    "neuron_extreme",
    "output_range",
    "solve_model",
]
