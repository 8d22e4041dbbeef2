r"""Training for the sup norm: refits of a trained network that lower its *largest* error.

The certificate needs :math:`\sup_{Z_w} |\varphi_u/u_s - N|`, not a mean. From a trained
:class:`~verify.network.core.ReluNetwork` and the model's target (floats), this stage computes

* :func:`chebyshev_refit` -> :class:`RefitResult`: the output layer refitted by a Chebyshev
  (minimax) linear program on a point set that an exchange loop grows with the worst points it
  finds (a dense validation set, then local ascent from its worst points), the hidden layers kept;
* :func:`train_for_sup` -> :class:`TrainedNetwork`: a model's network trained (torch) and refitted,
  with the figures ``verify train`` and ``verify sweep`` print.

Sampled errors are lower estimates of the sup; the certified bound is computed by
:mod:`verify.epsilon`. It sits above :mod:`verify.solvers` (the LP) and below the applications.
"""

from __future__ import annotations

from verify.training.fit import TrainedNetwork, train_for_sup
from verify.training.minimax import RefitResult, chebyshev_refit

__all__ = ["RefitResult", "TrainedNetwork", "chebyshev_refit", "train_for_sup"]
