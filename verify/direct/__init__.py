r"""The direct route on phi_u itself (no network): the baseline the network route is judged against.

From the model's exact constraint phi_u and bound :math:`\bar u` (:mod:`verify.model`) and a
validated gain (:mod:`verify.gains`), this stage computes the largest level c it can prove with

.. math::

    E(P, c) = \{z : z^\top P z \le c\} \subseteq \{z : |\phi_u(z, Kz)| \le \bar u\}

(phi_u defined on all of it), together with a refuted level just above and its counterexample: it
bounds from above what any network-based level can reach.

Modules
-------
:mod:`.results`
    the result types (:class:`RayCastResult`, :class:`Counterexample`, :class:`DirectCheck`,
    :class:`DirectResult`);
:mod:`.enclosure`
    the rigorous primitives (:class:`DirectProblem`): enclosures of phi_u over boxes and at points,
    the inside-leaf decision, tangent-plane bounds of z'Pz, the dyadic root box;
:mod:`.leafrule`
    the trusted kernel's own inside-leaf rule, which closes every inside leaf
    (:class:`KernelInsideRule`): the tree claims only what the kernel accepts;
:mod:`.fixed`
    the fixed-level depth-first branch and bound (:func:`certify_direct`);
:mod:`.raycast`
    ray casting for an upper estimate and a refuting point (:func:`ray_cast_limit`);
:mod:`.search`
    the largest level, best first or by bisection (:func:`direct_level`);
:mod:`.tree`
    the tree format and a producer-side replay (:func:`replay_direct_tree`; not a check: the
    trusted kernel is the only checker).

The certificate (``verify certify --method direct``) is assembled in :mod:`verify.certify.direct`.
"""

from verify.direct.enclosure import DirectProblem, box_qp, check_level, lower_below
from verify.direct.fixed import BOUNDARY_PROBES, DIRECT_MAX_BOXES, certify_direct
from verify.direct.leafrule import KernelInsideRule
from verify.direct.raycast import RAY_DIRECTIONS, RAY_GRID, RAY_T_MAX, ray_cast_limit
from verify.direct.results import (
    LEAF_KINDS,
    Counterexample,
    DirectCheck,
    DirectResult,
    Point,
    RayCastResult,
    exact_double,
)
from verify.direct.search import direct_level
from verify.direct.tree import replay_direct_tree

__all__ = [
    "BOUNDARY_PROBES",
    "DIRECT_MAX_BOXES",
    "LEAF_KINDS",
    "RAY_DIRECTIONS",
    "RAY_GRID",
    "RAY_T_MAX",
    "Counterexample",
    "DirectCheck",
    "DirectProblem",
    "DirectResult",
    "KernelInsideRule",
    "Point",
    "RayCastResult",
    "box_qp",
    "certify_direct",
    "check_level",
    "direct_level",
    "exact_double",
    "lower_below",
    "ray_cast_limit",
    "replay_direct_tree",
]
