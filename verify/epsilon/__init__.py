r"""The approximation error bound: :math:`\varepsilon \ge \sup_{Z_w} |\varphi_u/u_s - N|`.

From a flat model (:class:`~verify.model.model.FlatModel`: the target :math:`t = \varphi_u/u_s`
and the workspace box :math:`Z_w`) and a :class:`~verify.network.core.ReluNetwork` :math:`N`
over its network inputs, this stage computes

* a **certified** upper bound with a witness (a rigorous lower bound) and the box tree the trusted
  kernel re-checks (:func:`certify_epsilon` -> :class:`EpsilonResult`);
* a **second pass** that refutes or verifies a claimed epsilon by MILP, independently of the tree
  (:func:`search_error_counterexample` -> :class:`ErrorSearchResult`);
* the paper's **grid estimate**, a lower estimate kept as the baseline (:func:`grid_estimate` ->
  :class:`GridEstimate`);
* the rigorous error at a point (:func:`point_error`) and over one box (:func:`leaf_bound`).

Modules, in the order they build on each other:

========================  =====================================================================
:mod:`.results`           the result types (frozen, ``to_dict`` / ``from_dict``)
:mod:`.numbers`           exact values, ``arb`` endpoints, rounding epsilon to a short decimal
:mod:`.inputs`            checks of the network, the box and the options
:mod:`.program`           the target compiled with forward-mode derivatives (float balls, ``arb``)
:mod:`.enclosure`         mean-value enclosures of the error over a box (float steering, rigorous)
:mod:`.witness`           rigorous lower bounds at points, sampling and local ascent
:mod:`.certify`           the box branch and bound and its kernel tree
:mod:`.search`            the MILP counterexample search (affine estimators, tilted networks)
:mod:`.grid`              the paper's grid estimate
========================  =====================================================================

Every tolerance is named in :mod:`verify.numeric.tolerances` (``EPSILON_*``) and passed as a
keyword default. Importing this package loads neither Pyomo nor HiGHS (the MILP search imports
them when it runs) nor scipy (the local ascent does).
"""

from __future__ import annotations

from verify.epsilon.certify import certify_epsilon
from verify.epsilon.enclosure import leaf_bound
from verify.epsilon.grid import grid_estimate
from verify.epsilon.results import EpsilonResult, ErrorSearchResult, GridEstimate
from verify.epsilon.search import search_error_counterexample
from verify.epsilon.witness import point_error

__all__ = [
    "EpsilonResult",
    "ErrorSearchResult",
    "GridEstimate",
    "certify_epsilon",
    "grid_estimate",
    "leaf_bound",
    "point_error",
    "search_error_counterexample",
]
