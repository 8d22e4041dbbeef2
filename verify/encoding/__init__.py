"""Stage ``encoding``: the network as a mixed-integer program, and what it computes by MILP.

From a :class:`verify.network.ReluNetwork` and valid neuron bounds (:mod:`verify.bounds`):

* :mod:`.bigm` -- the big-M Pyomo block (its formulation in LaTeX in the docstring) and the whole
  models the stages solve on it (output extremes, per-neuron bounds, the inclusion search's
  ellipsoid MILP, the SCIP epigraph MIQP); the only module outside :mod:`verify.solvers` that
  imports Pyomo;
* :mod:`.extremes` -- exact output ranges (:func:`output_range`), per-neuron MILP extremes and
  the MILP tightening of neuron bounds (:func:`milp_tightened_bounds`), solved through
  :mod:`verify.solvers`.

Importing this package imports Pyomo.
"""

from verify.encoding.bigm import FORMULATIONS, NetworkBlock, add_network_block, add_partial_block
from verify.encoding.extremes import (
    ExtremeResult,
    RangeResult,
    best_sample,
    milp_tightened_bounds,
    network_extreme,
    neuron_extreme,
    output_range,
)

__all__ = [
    "FORMULATIONS",
    "ExtremeResult",
    "NetworkBlock",
    "RangeResult",
    "add_network_block",
    "add_partial_block",
    "best_sample",
    "milp_tightened_bounds",
    "network_extreme",
    "neuron_extreme",
    "output_range",
]
