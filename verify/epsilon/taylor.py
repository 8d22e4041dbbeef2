r"""Second-order, kink-aware leaves of the certified tree: a Taylor model of the target and the
network handled exactly, piece by piece.

On a box :math:`B = [m - r, m + r]` the target :math:`t = \varphi_u/u_s` is
:math:`t(x) = t(m) + \nabla t(m)(x - m) + R(x)` with :math:`|R| \le \rho = \tfrac12 \sum_{ij}
|H_{ij}(B)| r_i r_j` (an interval Hessian over the box). The network is affine on each *phase
piece* of the box: the neurons whose sign over the box is not proven are split, layer by layer,
into ``pre <= 0`` and ``pre >= 0``. On a piece with split rows :math:`a_k (x - m) \le b_k` and
:math:`N(x) = n_0 + n (x - m)`, weak duality with the box kept as the domain gives, for any
multipliers :math:`y \ge 0` and each sign :math:`s`,

.. math::
    \sup_{\text{piece}} s\,(t - N) \;\le\; s (t(m) - n_0) + \sum_k y_k b_k
    + \sum_i \Big| s (\nabla t(m)_i - n_i) - \sum_k y_k a_{ki} \Big| r_i + \rho .

The bound converges quadratically in the box size, across kinks too (the first-order rule of
:mod:`verify.epsilon.enclosure` is first order wherever a box straddles a kink). This module
*proposes* such leaves (the phase tree and the multipliers, found in floating point: a closed form
for one split row, a small LP through :func:`verify.solvers.lp.solve_lp` for more); the number
published is the trusted kernel's own evaluation of the leaf
(:class:`verify.check.LeafRules`, the rule of ``verify.check.kernel`` item 7b), so a leaf is
never claimed tighter than it is checked.

A leaf, as written in ``proof.epsilon_tree``::

    {"taylor": [{"split": [0, 3]}, {"y+": [0.0123], "y-": [0]}, {"y+": [0], "y-": [0.5]}]}

(the phase tree in pre-order: a split of neuron 3 of layer 0, its ``pre <= 0`` piece, then its
``pre >= 0`` piece, each with one multiplier per split row on its path).
"""

from __future__ import annotations

import json
import threading
from collections import OrderedDict
from collections.abc import Sequence
from functools import lru_cache
from itertools import combinations
from math import comb
from fractions import Fraction
from typing import TYPE_CHECKING, Any

import numpy as np
from flint import fmpq

from verify.check import CheckFailure, LeafRules, load_exact
from verify.epsilon.program import EnclosureUndefined
from verify.numeric.tolerances import EPSILON_CLARKE_STABLE_TOL

if TYPE_CHECKING:  # pragma: no cover
    from verify.epsilon.enclosure import BoxEvaluator

__all__ = ["MAX_PIECES", "TaylorLeaves", "VertexCache", "exact_leaf", "piece_bound"]

#: Largest number of phase pieces a proposed leaf may have (beyond it the box is split instead).
MAX_PIECES = 64
#: Largest number of candidate vertices of the dual (``C(d + k, k)`` for ``k`` split rows in ``d``
#: inputs) enumerated; beyond it the dual is an LP.
MAX_VERTICES = 2000
#: Pieces whose multipliers are computed together (a piece above the caller's limit ends a proposal
#: after its chunk).
_CHUNK = 8
#: Multipliers at most this are written as 0 (they are the rounding noise of a zero, which would
#: otherwise depend on the order of floating-point operations, hence on the BLAS build).
_NOISE = 1e-12
#: Significant digits of a published multiplier (any ``y >= 0`` is valid: fewer digits cost
#: tightness only, about 1e-6 of a piece's bound at 6, and keep certificates small).
MULTIPLIER_DIGITS = 6


def _short(y: float) -> float:
    """``y >= 0`` rounded to :data:`MULTIPLIER_DIGITS` significant digits (its ``repr`` is the
    short decimal the certificate states); 0, as the integer 0 (one character in the file), at most
    :data:`_NOISE`."""
    return 0 if y <= _NOISE else float(f"{y:.{MULTIPLIER_DIGITS}g}")


def _dual_value(c0: float, c: np.ndarray, A: np.ndarray, b: np.ndarray, r: np.ndarray, y: np.ndarray) -> float:
    """The weak-duality bound ``c0 + y b + sum_i |c_i - (A'y)_i| r_i`` that multipliers ``y`` give
    (floats; the kernel evaluates the same expression exactly)."""
    return c0 + float(y @ b) + float(np.abs(c - y @ A) @ r)


def piece_bound(c0: float, c: np.ndarray, rows: Sequence[tuple[np.ndarray, float]], r: np.ndarray,
                cache: VertexCache | None = None) -> tuple[float, list[float]]:
    r"""Multipliers ``y >= 0`` for :math:`\max c_0 + c\,u` over :math:`\{|u_i| \le r_i,\ a_k u \le b_k\}`
    and the weak-duality bound they give (floats, not rigorous).

    Parameters
    ----------
    c0, c
        The affine objective.
    rows
        The split rows ``(a_k, b_k)``.
    r
        The half-widths of the box.
    cache
        A :class:`VertexCache` shared by the pieces and signs of one leaf (the same multipliers,
        found sooner).

    Returns
    -------
    tuple
        ``(bound, y)``: ``bound = c0 + sum y_k b_k + sum_i |c_i - sum_k y_k a_ki| r_i`` with the
        (rounded) ``y``. The dual optimum: for one row the dual is a convex piecewise-linear
        function of one variable, minimal at 0 or a breakpoint; for a few rows, the best vertex
        of its arrangement (:func:`_dual_vertices`); beyond :data:`MAX_VERTICES` vertices, an LP.
    """
    k = len(rows)
    if k == 0:
        return c0 + float(np.abs(c) @ r), []
    A = np.array([a for a, _ in rows])
    b = np.array([bb for _, bb in rows])

    def dual(y: np.ndarray) -> float:
        return _dual_value(c0, c, A, b, r, y)

    if k == 1:
        a = A[0]
        slope = b[0] + float(np.abs(a) @ r)
        if slope < 0:  # the piece is empty: the bound decreases without end
            y1 = (abs(c0) + float(np.abs(c) @ r) + 1.0) / -slope
        else:
            with np.errstate(divide="ignore", invalid="ignore"):
                br = np.where(a != 0, c / a, -1.0)
            cand = np.concatenate([[0.0], br[br > 0]])
            vals = c0 + cand * b[0] + np.abs(c[None, :] - cand[:, None] * a[None, :]) @ r
            y1 = float(cand[int(np.argmin(vals))])
        y = [_short(y1)]
        return dual(np.array(y)), y
    if comb(c.size + k, k) <= MAX_VERTICES:
        y_v = _dual_vertices(c, A, b, r, cache)
        if y_v is not None:
            y = [_short(float(v)) for v in y_v]
            return dual(np.array(y)), y
    # the dual LP: min sum y b + sum s r  s.t.  s_i >= +-(c - A'y)_i, 0 <= y <= cap, s >= 0
    from verify.solvers.lp import solve_lp

    d = c.size
    scale = abs(c0) + float(np.abs(c) @ r) + 1.0
    anorm = np.abs(A) @ r + np.abs(b)
    cap = 1e6 * scale / np.maximum(anorm, 1e-300)
    cost = np.concatenate([b, r])
    M = np.zeros((2 * d, k + d))
    M[:d, :k], M[:d, k:] = A.T, np.eye(d)
    M[d:, :k], M[d:, k:] = -A.T, np.eye(d)
    res = solve_lp(cost, M, np.concatenate([c, -c]), np.full(2 * d, np.inf),
                   np.zeros(k + d), np.concatenate([cap, np.full(d, np.inf)]))
    if res.status != "optimal" or res.x is None:
        return float("inf"), [0] * k
    y = [_short(float(v)) for v in res.x[:k]]
    return dual(np.array(y)), y


@lru_cache(maxsize=None)
def _subsets(n: int, k: int) -> np.ndarray:
    """The k-subsets of range(n) as rows of an index array."""
    return np.array(list(combinations(range(n), k)))


class VertexCache:
    """The vertex systems of :func:`_dual_vertices` (and their inverses, for :func:`_group_bounds`),
    shared by the pieces and signs of a leaf and kept, least recently used first out, across leaves.

    The candidate vertices solve ``M y = h`` for the k-subsets ``M`` of the hyperplanes ``[A'; I]``
    (``h = [c; 0]``). Two facts make most of that work common to the pieces of a leaf:

    * negating row ``k`` of ``A`` (the two phases of a split neuron give the rows ``(a, -f)`` and
      ``(-a, f)``) negates ``y_k`` in every vertex: ``M_A = D M_{A0} S`` with sign matrices ``D, S``
      (``S`` that of the rows), so ``|det|`` is unchanged and ``y = S solve(M_{A0}, h)``; in a
      one-hidden-layer network every piece of a leaf has the same rows up to signs, and those rows
      are the first layer's weights, so leaves that split the same neurons share them too;
    * the two signs of the bound (``c`` and ``-c``, same rows) have opposite vertices.

    Both are exact in floating point (IEEE arithmetic commutes with negation, and the pivoting of
    the factorisation depends on magnitudes only), so :func:`_dual_vertices` finds the multipliers
    of the uncached computation, bit for bit, whatever the cache holds. The cache holds, per
    sign-normalised ``A0``, the non-singular subsets and their matrices (and their inverses once
    asked for), at most ``max_bytes`` of them, and the last solve (for the opposite sign). One
    cache serves one thread.
    """

    def __init__(self, max_bytes: int = 64 << 20) -> None:
        self.entries: OrderedDict[bytes, list[Any]] = OrderedDict()  # key -> [system or None, inverse or None, bytes]
        self.max_bytes = max_bytes
        self.bytes = 0
        self.last: tuple[bytes, bytes, np.ndarray] | None = None

    @staticmethod
    def key(A0: np.ndarray) -> bytes:
        """The cache key of sign-normalised rows ``A0`` (their number and their bytes)."""
        return A0.shape[0].to_bytes(2, "little") + A0.tobytes()

    @staticmethod
    def normalise(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(S, A0)``: the row signs ``S`` (the sign of each row's first non-zero entry, +1 for a
        zero row) and ``A0 = S A``, whose rows start positive."""
        first = A[:, 0]
        if not np.all(first != 0):  # a row starting with 0: its first non-zero entry
            nz = A != 0
            first = np.where(nz.any(axis=1), A[np.arange(A.shape[0]), np.argmax(nz, axis=1)], 1.0)
        S = np.where(first < 0, -1.0, 1.0)
        return S, A * S[:, None]

    def _entry(self, A0: np.ndarray, key: bytes) -> list[Any]:
        entry = self.entries.get(key)
        if entry is None:
            k, d = A0.shape
            H = np.vstack([A0.T, np.eye(k)])
            idx = _subsets(d + k, k)
            M = H[idx]  # (n, k, k)
            ok = np.abs(np.linalg.det(M)) > 1e-12
            sysm = (M[ok], idx[ok]) if ok.any() else None
            entry = [sysm, None, 0 if sysm is None else sysm[0].nbytes + sysm[1].nbytes]
            self.entries[key] = entry
            self.bytes += entry[2]
        else:
            self.entries.move_to_end(key)
        return entry

    def system(self, A0: np.ndarray, key: bytes) -> tuple[np.ndarray, np.ndarray] | None:
        """The non-singular subsets of ``[A0'; I]`` (index rows) and their matrices, or None."""
        return self._entry(A0, key)[0]  # type: ignore[no-any-return]

    def inverse(self, A0: np.ndarray, key: bytes) -> tuple[np.ndarray, np.ndarray] | None:
        """The inverses of the non-singular vertex systems of ``A0`` and their subsets (as
        :meth:`system`), or None."""
        entry = self._entry(A0, key)
        if entry[0] is None:
            return None
        inv = entry[1]
        if inv is None:
            inv = entry[1] = np.linalg.inv(entry[0][0])
            entry[2] += inv.nbytes
            self.bytes += inv.nbytes
        return inv, entry[0][1]

    def trim(self) -> None:
        """Forget the least recently used systems beyond :attr:`max_bytes` (never the newest)."""
        while self.bytes > self.max_bytes and len(self.entries) > 1:
            _, entry = self.entries.popitem(last=False)
            self.bytes -= entry[2]


def _dual_vertices(c: np.ndarray, A: np.ndarray, b: np.ndarray, r: np.ndarray,
                   cache: VertexCache | None = None) -> np.ndarray | None:
    """The minimiser of the dual ``phi(y) = y b + sum_i r_i |c_i - (A'y)_i|`` over ``y >= 0`` among
    the vertices of its arrangement: ``phi`` is convex and piecewise linear, its pieces separated
    by the hyperplanes ``(A'y)_i = c_i`` and the orthant's facets ``y_j = 0``; bounded below, it
    attains its minimum at a vertex (every cell in the orthant is pointed). ``None`` if no vertex.
    ``cache`` (:class:`VertexCache`) shares the vertex systems between calls."""
    k, d = A.shape
    cache = VertexCache() if cache is None else cache
    S, A0 = VertexCache.normalise(A)
    key = VertexCache.key(A0)
    sysm = cache.system(A0, key)
    if sysm is None:
        return None
    Mok, iok = sysm
    ckey = c.tobytes()
    last = cache.last
    if last is not None and last[0] == key and last[1] == (-c).tobytes():
        Y0 = -last[2]
    else:
        h = np.concatenate([c, np.zeros(k)])
        Y0 = np.linalg.solve(Mok, h[iok][..., None])[..., 0]
    cache.last = (key, ckey, Y0)
    Y = Y0 * S[None, :]
    Y = Y[np.all(Y >= -1e-12, axis=1)]
    if Y.size == 0:
        return None
    Y = np.maximum(Y, 0.0)
    vals = Y @ b + np.abs(c[None, :] - Y @ A) @ r
    return Y[int(np.argmin(vals))]


def _group_bounds(cols: list[tuple[float, np.ndarray, list[tuple[np.ndarray, float]]]], r: np.ndarray,
                  cache: VertexCache) -> list[tuple[float, list[float]]]:
    """:func:`piece_bound` for many objectives ``(c0, c, rows)`` at once (the pieces and signs of one
    leaf): the columns whose rows are, up to the signs of whole rows, the same ``A0`` share the
    inverses of the vertex systems (:meth:`VertexCache.inverse`; in a one-hidden-layer network the
    rows are the first layer's weights, so one set serves every leaf that splits the same neurons);
    the others (and, as a guard, a column without a feasible vertex, which cannot happen: y = 0 is
    one) go through :func:`piece_bound` one by one. Each
    column's multipliers are its best vertex's (rounded as :func:`piece_bound` rounds them): any
    ``y >= 0`` is valid, and the kernel evaluates the bound they give."""
    out: list[tuple[float, list[float]] | None] = [None] * len(cols)
    groups: dict[bytes, list[int]] = {}
    norm: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}  # col -> (S, A0, A, b)
    d = r.size
    for q, (_, c, rows) in enumerate(cols):
        k = len(rows)
        if k < 2 or comb(d + k, k) > MAX_VERTICES:
            continue
        A = np.array([a for a, _ in rows])
        b = np.array([bb for _, bb in rows])
        S, A0 = VertexCache.normalise(A)
        key = VertexCache.key(A0)
        groups.setdefault(key, []).append(q)
        norm[q] = (S, A0, A, b)
    for key, qs in groups.items():
        A0 = norm[qs[0]][1]
        k = A0.shape[0]
        inv = cache.inverse(A0, key)
        if inv is None:
            continue
        Minv, iok = inv
        C = np.array([cols[q][1] for q in qs])  # (m, d)
        H = np.hstack([C, np.zeros((len(qs), k))])  # (m, d + k)
        Sm = np.array([norm[q][0] for q in qs])  # (m, k)
        Y = np.matmul(Minv[None], H[:, iok][..., None])[..., 0] * Sm[:, None, :]  # (m, n, k)
        feas = np.all(Y >= -1e-12, axis=2)  # (m, n)
        Y = np.maximum(Y, 0.0)
        Am = np.array([norm[q][2] for q in qs])  # (m, k, d)
        bm = np.array([norm[q][3] for q in qs])  # (m, k)
        vals = np.matmul(Y, bm[..., None])[..., 0] + np.abs(C[:, None, :] - np.matmul(Y, Am)) @ r  # (m, n)
        vals = np.where(feas, vals, np.inf)
        best = np.argmin(vals, axis=1)
        for j, q in enumerate(qs):
            if not np.isfinite(vals[j, best[j]]):
                continue  # no vertex: piece_bound's own fallback
            c0, c, _ = cols[q]
            _, _, A, b = norm[q]
            y = [_short(float(v)) for v in Y[j, best[j]]]
            out[q] = (_dual_value(c0, c, A, b, r, np.array(y)), y)
    return [o if o is not None else piece_bound(c0, c, rows, r, cache) for o, (c0, c, rows) in zip(out, cols)]


class TaylorLeaves:
    """Proposes second-order leaves for boxes and has the kernel evaluate them.

    Parameters
    ----------
    ev
        The box evaluator (model, network, compiled target).
    doc
        The error-bound claim document of the model and network (see
        :func:`verify.epsilon.claim.error_bound_claim`), from which the kernel's leaf rule is built.
    stable_tol
        Relative tolerance of the phase classification (a neuron whose range over the box is
        within ``stable_tol`` times its size of 0 is split), so that every sign taken as proven
        here is proven by the kernel.
    max_pieces
        Largest number of phase pieces of a leaf (:data:`MAX_PIECES`).
    """

    def __init__(self, ev: BoxEvaluator, doc: dict[str, Any], *, stable_tol: float = EPSILON_CLARKE_STABLE_TOL,
                 max_pieces: int = MAX_PIECES) -> None:
        self.ev = ev
        self.rules = LeafRules(load_exact(json.dumps(doc), "error-bound claim"))
        self.stable_tol = stable_tol
        self.max_pieces = max_pieces
        self.W = ev.W
        self.b = ev.b
        self._local = threading.local()  # one VertexCache per thread, kept across leaves

    # -- floats ----------------------------------------------------------------------------------
    def estimate(self, lo: np.ndarray, hi: np.ndarray, grad_rad: np.ndarray,
                 limit: float = float("inf")) -> tuple[np.ndarray, list[dict[str, Any] | None]]:
        """Float estimates of the second-order bound for boxes (rows of ``lo``, ``hi``) and the
        proposed leaves (``None`` where none is proposed: too many pieces, phi_u undefined, or a
        piece above ``limit``: see :meth:`propose`).

        ``grad_rad`` is the radius of the target's gradient ball over each box (from
        :meth:`~verify.epsilon.program.Program.eval_np`, divided by ``u_scale``); the Taylor
        remainder is estimated by ``1/2 sum_i grad_rad_i r_i`` (the rigorous one uses the Hessian).
        """
        ev = self.ev
        mid = (lo + hi) / 2
        rad = (hi - lo) / 2
        N = mid.shape[0]
        t0, _, g0, _ = ev.prog.eval_np(mid, np.zeros_like(mid))  # value and gradient at the centre
        t0, g0 = t0 / ev.us_f, g0 / ev.us_f
        rho = 0.5 * np.sum(np.where(np.isfinite(grad_rad), grad_rad, np.inf) * rad, axis=1)
        out = np.full(N, np.inf)
        nodes: list[dict[str, Any] | None] = [None] * N
        pats = ev.clarke_patterns(lo, hi, self.stable_tol)
        stable = ~(pats == 2).any(axis=1)
        ok = np.isfinite(t0) & np.isfinite(rho) & np.isfinite(g0).all(axis=1)
        if (stable & ok).any():
            s = np.flatnonzero(stable & ok)
            nm, _ = ev.clarke_np(lo[s], hi[s])
            e0 = t0[s] - ev.net.forward(mid[s])
            out[s] = np.abs(e0) + np.sum(np.abs(g0[s] - nm) * rad[s], axis=1) + rho[s]
            leaf = {"taylor": [{"y+": [], "y-": []}]}
            for i in s:
                nodes[i] = leaf
        first = self.W[0].shape[0] if len(self.W) > 1 else 0
        open0 = (pats[:, :first] == 2).sum(axis=1)
        for i in np.flatnonzero(~stable & ok & (open0 <= np.log2(self.max_pieces))):
            bnd, node = self.propose(mid[i], rad[i], float(t0[i]), g0[i], float(rho[i]), limit)
            out[i], nodes[i] = bnd, node
        return out, nodes

    def propose(self, m: np.ndarray, r: np.ndarray, t0: float, g0: np.ndarray, rho: float,
                limit: float = float("inf")) -> tuple[float, dict[str, Any] | None]:
        """The phase tree and multipliers for one box (midpoint ``m``, half-widths ``r``), given
        the target's value ``t0`` and gradient ``g0`` at ``m`` and the remainder ``rho``.

        The phase tree is built first (no LP); beyond :attr:`max_pieces` pieces nothing is
        proposed. Then the pieces' multipliers, a few pieces at a time (:func:`_group_bounds`);
        once a piece's bound exceeds ``limit`` the rest is not computed.

        Returns
        -------
        tuple
            ``(bound, leaf)``: the float bound and the ``{"taylor": [...]}`` leaf; ``(inf, None)``
            beyond :attr:`max_pieces` pieces; ``(b, None)`` with ``b > limit`` the largest piece
            bound computed before the work ended.
        """
        W, b = self.W, self.b
        last = len(W) - 1
        d = m.size
        nodes: list[dict[str, Any]] = []
        pieces: list[tuple[int, list[tuple[np.ndarray, float]], np.ndarray]] = []  # (node, rows, output form)
        tol = self.stable_tol

        def pre(k: int, post: np.ndarray) -> np.ndarray:
            F = W[k] @ post
            F[:, 0] += b[k]
            return F

        def walk(k: int, F: np.ndarray, rows: list[tuple[np.ndarray, float]], split: dict[int, bool]) -> bool:
            while k < last:
                spread = np.abs(F[:, 1:]) @ r
                size = np.abs(F[:, 0]) + spread
                act = F[:, 0] - spread > tol * size
                dead = F[:, 0] + spread < -tol * size
                open_ = [j for j in np.flatnonzero(~(act | dead)) if j not in split]
                if open_:
                    j = int(open_[0])
                    nodes.append({"split": [k, j]})
                    a = F[j, 1:].copy()
                    if not walk(k, F, rows + [(a, -float(F[j, 0]))], {**split, j: False}):
                        return False
                    return walk(k, F, rows + [(-a, float(F[j, 0]))], {**split, j: True})
                on = act.astype(float)
                for j, v in split.items():
                    on[j] = float(v)
                k += 1
                F = pre(k, F * on[:, None])
                split = {}
            if len(pieces) >= self.max_pieces:
                return False
            nodes.append({})
            pieces.append((len(nodes) - 1, rows, F[0]))
            return True

        F0 = pre(0, np.hstack([m[:, None], np.eye(d)]))
        if not walk(0, F0, [], {}):
            return float("inf"), None
        cache = getattr(self._local, "cache", None)
        if cache is None:
            cache = self._local.cache = VertexCache()
        worst = -np.inf
        for start in range(0, len(pieces), _CHUNK):  # in chunks: a piece above ``limit`` ends the work
            part = pieces[start:start + _CHUNK]
            cols = [(s * (t0 - float(nf[0])), s * (g0 - nf[1:]), rows) for _, rows, nf in part for s in (1.0, -1.0)]
            for q, (val, y) in enumerate(_group_bounds(cols, r, cache)):
                nodes[part[q // 2][0]]["y+" if q % 2 == 0 else "y-"] = y
                worst = max(worst, val + rho)
            if worst > limit:
                break
        cache.trim()
        if worst > limit:
            return float(worst), None
        return float(worst), {"taylor": nodes}

    # -- rigorous --------------------------------------------------------------------------------
    def rigorous(self, lo: Sequence[fmpq], hi: Sequence[fmpq], leaf: dict[str, Any]) -> Fraction:
        """The kernel's bound of the leaf over the box with exact endpoints (the largest over its
        pieces and signs, exact). Raises :class:`~verify.epsilon.program.EnclosureUndefined` where
        the kernel's rule does not apply (phi_u may be undefined, a sign not proven)."""
        lo_q = [Fraction(int(x.p), int(x.q)) for x in lo]
        hi_q = [Fraction(int(x.p), int(x.q)) for x in hi]
        node = exact_leaf(leaf)
        try:
            return self.rules.taylor_bound(lo_q, hi_q, node)
        except CheckFailure as exc:
            raise EnclosureUndefined(str(exc)) from None


def exact_leaf(leaf: Any) -> Any:
    """The leaf with every number as the exact value its JSON text states (``Fraction(repr(x))``
    for a float, as the kernel's reader parses the decimal ``json`` writes): what the kernel reads
    back from the certificate, without the round trip through text."""
    if isinstance(leaf, dict):
        return {k: exact_leaf(v) for k, v in leaf.items()}
    if isinstance(leaf, list):
        return [exact_leaf(v) for v in leaf]
    if isinstance(leaf, bool) or not isinstance(leaf, (int, float)):
        return leaf
    if leaf == 0:
        return _ZERO
    return Fraction(repr(leaf)) if isinstance(leaf, float) else Fraction(leaf)


_ZERO = Fraction(0)
