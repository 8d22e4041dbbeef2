r"""The direct tree format, and a producer-side replay of it (:func:`replay_direct_tree`).

A tree is the pre-order bisection format of ``proof.epsilon_tree`` in :mod:`verify.check.kernel`
(an int = split dimension at the midpoint, -1 = leaf), with one kind (``'outside'``/``'inside'``)
per leaf in pre-order, over a root box that contains :math:`E(P, c)`.

**This replay is not a check.** It re-runs the search's own leaf decisions (the code that built the
tree: the toolkit's enclosures, and for an inside leaf the kernel's rule the search consults,
:meth:`~verify.direct.enclosure.DirectProblem.inside_leaf`) on the tree's leaves, so it is a consistency test of the search's bookkeeping (the root box,
the serialisation of the tree, the leaf kinds), used by the tests and ``bench/bench_direct.py``;
it is not independent evidence and no verdict rests on it. The certificate
(:mod:`verify.certify.direct`) is judged by the trusted kernel alone
(:class:`verify.check.kernel.DirectCertificate`, with its own arithmetic), which is the only checker.
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction
from typing import TYPE_CHECKING

import numpy as np
from flint import arb

from verify.direct.enclosure import DirectProblem, check_level
from verify.direct.results import LEAF_KINDS, Point
from verify.errors import DimensionError, InputError

if TYPE_CHECKING:  # pragma: no cover
    from verify.gains import Gain
    from verify.model import FlatModel

__all__ = ["replay_direct_tree"]


def replay_direct_tree(
    model: FlatModel,
    gain: Gain,
    level: float,
    root_lower: Point,
    root_upper: Point,
    tree: Sequence[int],
    leaf_kinds: Sequence[str],
) -> int:
    """Replay a direct tree with the producer's own enclosures: the root contains E(P, level)
    (exact), the tree tiles the root (pre-order, complete by construction), and each leaf
    re-validates as its kind.

    A consistency test of the search and its serialisation, not a check (see the module
    docstring): the certificate's verdict comes from the trusted kernel alone.

    Parameters
    ----------
    model, gain
        The flat model and the gain the tree was built for.
    level
        The level c claimed.
    root_lower, root_upper
        The root box.
    tree, leaf_kinds
        The pre-order tree and the kind of each leaf.

    Returns
    -------
    int
        The number of leaves.

    Raises
    ------
    InputError
        A malformed tree, or a leaf (or the root) that does not re-validate (one line naming it).
    """
    c = check_level(level)
    D = DirectProblem(model, gain)
    rlo = np.asarray(root_lower, dtype=float)
    rhi = np.asarray(root_upper, dtype=float)
    if rlo.shape != (D.n,) or rhi.shape != (D.n,):
        raise DimensionError(f"root: expected {D.n} lower and upper bounds, found {rlo.shape}, {rhi.shape}")
    if not D.root_contains(rlo, rhi, c):
        raise InputError(f"root: the box does not contain E(P, {c!r})")
    c_arb = arb(c)
    stack = [(rlo, rhi)]
    pos = leaf = 0
    while stack:
        if pos >= len(tree):
            raise InputError("tree: ends before the root box is tiled")
        lo, hi = stack.pop()
        t = tree[pos]
        pos += 1
        if t == -1:
            if leaf >= len(leaf_kinds):
                raise InputError("leaf_kinds: fewer kinds than leaves")
            kind = leaf_kinds[leaf]
            leaf += 1
            if kind == "outside":
                L, _ = D.qmin(lo, hi)
                if not L > c_arb:
                    raise InputError(f"leaf {leaf - 1}: 'outside' box {lo.tolist()}..{hi.tolist()} meets E(P, {c!r})")
            elif kind == "inside":
                if not D.inside_leaf(lo, hi)[0]:
                    raise InputError(f"leaf {leaf - 1}: 'inside' box {lo.tolist()}..{hi.tolist()}: the enclosure, or the "
                                     f"kernel's inside rule, does not keep phi_u within +-u_bar")
            else:
                raise InputError(f"leaf_kinds[{leaf - 1}]: expected one of {', '.join(LEAF_KINDS)}, found {kind!r}")
            continue
        if isinstance(t, bool) or not isinstance(t, (int, np.integer)) or not 0 <= int(t) < D.n:
            raise InputError(f"tree[{pos - 1}]: expected -1 or a split dimension in 0..{D.n - 1}, found {t!r}")
        k = int(t)
        m = 0.5 * (lo[k] + hi[k])
        if Fraction(m) * 2 != Fraction(float(lo[k])) + Fraction(float(hi[k])):
            raise InputError(f"tree[{pos - 1}]: the midpoint is not exact in double precision (too deep)")
        hi_l = hi.copy()
        hi_l[k] = m
        lo_r = lo.copy()
        lo_r[k] = m
        stack.append((lo_r, hi))
        stack.append((lo, hi_l))
    if pos != len(tree):
        raise InputError("tree: entries after the root box is tiled")
    if leaf != len(leaf_kinds):
        raise InputError("leaf_kinds: more kinds than leaves")
    return leaf
