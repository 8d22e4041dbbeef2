"""Decoding a certificate's box trees: the pre-order bisection lists ``proof.epsilon_tree`` and
``proof.direct_tree`` turned into their leaf boxes (:func:`decode_box_tree`).

The walk is the kernel's, in floats: this is for drawing, statistics and proof summaries (the
report, the audit); the trusted kernel re-checks every tree exactly.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np

from verify.errors import InputError
from verify.numeric.arrays import readonly

__all__ = ["BoxTree", "decode_box_tree"]


@dataclass(frozen=True)
class BoxTree:
    """The leaves of a pre-order bisection tree (``proof.epsilon_tree``).

    Attributes
    ----------
    lower, upper
        Leaf boxes (``leaves x d``), in pre-order.
    depth
        Depth of each leaf (number of bisections from the root).
    splits
        Number of splits along each input.
    kinds
        Each leaf's kind, in pre-order: ``"first"`` for a ``-1`` leaf (the first-order rule of
        ``proof.epsilon_tree``), ``"taylor"`` for a ``{"taylor": ...}`` leaf (second order), the
        ``kind`` of a ``proof.direct_tree`` leaf (``"inside"`` or ``"outside"``).
    """

    lower: np.ndarray
    upper: np.ndarray
    depth: np.ndarray
    splits: np.ndarray
    kinds: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        for name in ("lower", "upper", "depth", "splits"):
            object.__setattr__(self, name, readonly(getattr(self, name)))

    @property
    def leaves(self) -> int:
        """Number of leaf boxes."""
        return int(self.depth.size)

    @property
    def max_depth(self) -> int:
        """Largest depth of a leaf (0 for a tree that is a single leaf, or no leaf)."""
        return int(self.depth.max()) if self.depth.size else 0

    def depth_histogram(self) -> dict[int, int]:
        """Number of leaves at each depth.

        Returns
        -------
        dict of int to int
            ``{depth: leaves}`` for the depths that occur, in increasing depth.
        """
        values, counts = np.unique(self.depth.astype(int), return_counts=True)
        return {int(v): int(c) for v, c in zip(values, counts)}

    def leaf_containing(self, x: Sequence[float]) -> int | None:
        """Index of a leaf box that contains ``x`` (closed boxes), or None.

        Parameters
        ----------
        x
            A point of the root box.

        Returns
        -------
        int or None
            The first leaf (in pre-order) whose closed box contains ``x``.
        """
        xa = np.asarray(x, dtype=float)
        hit = np.flatnonzero(np.all((self.lower <= xa) & (xa <= self.upper), axis=1))
        return int(hit[0]) if hit.size else None


def decode_box_tree(tree: Sequence[Any], lower: Sequence[float] | np.ndarray, upper: Sequence[float] | np.ndarray,
                    *, where: str = "proof.epsilon_tree") -> BoxTree:
    """Walk a pre-order bisection tree (an int = split at the midpoint along that input, lower half
    first; ``-1`` or an object with a ``kind`` = leaf) over the box ``lower..upper``.

    Parameters
    ----------
    tree
        The pre-order list (``proof.epsilon_tree`` or ``proof.direct_tree`` of a certificate).
    lower, upper
        The root box.
    where
        Field name used in error messages.

    Returns
    -------
    BoxTree
        The leaf boxes in pre-order, their depths and the splits per input.

    Raises
    ------
    InputError
        A malformed tree (an entry that is neither -1 nor an input index, too short or too long).
    """
    lo0 = np.asarray(lower, dtype=float)
    hi0 = np.asarray(upper, dtype=float)
    d = lo0.size
    if not isinstance(tree, (list, tuple)):
        raise InputError(f"{where}: expected a pre-order list")
    los: list[np.ndarray] = []
    his: list[np.ndarray] = []
    depths: list[int] = []
    kinds: list[str] = []
    splits = np.zeros(d, dtype=int)
    stack = [(lo0, hi0, 0)]
    pos = 0
    while stack:
        if pos >= len(tree):
            raise InputError(f"{where}: ends before the box is tiled")
        lo, hi, dep = stack.pop()
        t = tree[pos]
        pos += 1
        if isinstance(t, Mapping) or (not isinstance(t, bool) and t == -1):
            los.append(lo)
            his.append(hi)
            depths.append(dep)
            kinds.append(("taylor" if "taylor" in t else str(t.get("kind"))) if isinstance(t, Mapping) else "first")
            continue
        if isinstance(t, bool) or not isinstance(t, (int, Fraction)) or int(t) != t or not 0 <= int(t) < d:
            raise InputError(f"{where}[{pos - 1}]: expected -1 or a split dimension in 0..{d - 1}, found {t!r}")
        i = int(t)
        splits[i] += 1
        m = 0.5 * (lo[i] + hi[i])
        lo_r = lo.copy()
        lo_r[i] = m
        hi_l = hi.copy()
        hi_l[i] = m
        stack.append((lo_r, hi, dep + 1))
        stack.append((lo, hi_l, dep + 1))
    if pos != len(tree):
        raise InputError(f"{where}: has entries after the box is tiled")
    return BoxTree(np.array(los).reshape(-1, d), np.array(his).reshape(-1, d), np.array(depths), splits, tuple(kinds))
