"""Stage ``bounds``: valid pre-activation bounds of every neuron of a ReLU network over an input box.

From a :class:`verify.network.ReluNetwork` and a box; used by the encodings (big-M constants),
regions, level and epsilon stages. One module per method, each enclosed by the previous one:

* :mod:`.interval` -- interval arithmetic with outward rounding (:func:`interval_bounds`);
* :mod:`.lp` -- LP tightening over the triangle relaxation with safe dual-derived bounds and a
  small split branch and bound (:func:`lp_tightened_bounds`, :func:`safe_lp_bound`);
* MILP tightening lives with the MILP encoding:
  :func:`verify.encoding.extremes.milp_tightened_bounds`.

The result type is :class:`NeuronBounds` (:mod:`.types`). Pure numpy: importing this package
loads no solver (HiGHS is imported when an LP is first solved).
"""

from verify.bounds.interval import interval_bounds
from verify.bounds.lp import lp_tightened_bounds, safe_lp_bound
from verify.bounds.types import NeuronBounds, check_box

__all__ = ["NeuronBounds", "check_box", "interval_bounds", "lp_tightened_bounds", "safe_lp_bound"]
