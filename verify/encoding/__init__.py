"""Stage ``encoding``: the network as a mixed-integer program, and what it computes by MILP.

From a :class:`verify.network.ReluNetwork` and valid neuron bounds (:mod:`verify.bounds`):

* :mod:`.bigm` -- the big-M encoding of a network on a Pyomo block (its formulation in LaTeX in
  the docstring; handles in :class:`EncodedNetwork`) and the whole models the stages solve on it
  (output extremes, per-neuron bounds, the inclusion search's ellipsoid MILP, the SCIP epigraph
  MIQP);
* :mod:`.block` -- :class:`NetworkBlock`, the same encoding as a custom Pyomo block (OMLT-like)
  for users' own optimisation models (``m.net = NetworkBlock(net, lower=.., upper=..)``);
* :mod:`.extremes` -- exact output ranges (:func:`output_range`), per-neuron MILP extremes and
  the MILP tightening of neuron bounds (:func:`milp_tightened_bounds`), solved through
  :mod:`verify.solvers`.

These are the only modules outside :mod:`verify.solvers` that import Pyomo; importing this
package imports Pyomo.
"""

from verify.encoding.bigm import FORMULATIONS, EncodedNetwork, add_network_block, add_partial_block, encode_network
from verify.encoding.block import BLOCK_FORMULATIONS, NEURON_BOUNDS, NetworkBlock, NetworkBlockData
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
    "BLOCK_FORMULATIONS",
    "FORMULATIONS",
    "NEURON_BOUNDS",
    "EncodedNetwork",
    "ExtremeResult",
    "NetworkBlock",
    "NetworkBlockData",
    "RangeResult",
    "add_network_block",
    "add_partial_block",
    "best_sample",
    "encode_network",
    "milp_tightened_bounds",
    "network_extreme",
    "neuron_extreme",
    "output_range",
]
