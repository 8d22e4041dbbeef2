r"""Proof data for the inclusion :math:`E(P, c) \subseteq Z_K`: an activation tree with dual multipliers.

The tree is built by branch and bound in ``z``-space. A node is the polyhedron

.. math:: D = \{ z : \text{split rows of the path},\ l \le Tz \le u \},

each split fixing one neuron's phase (``pre <= 0`` or ``pre >= 0``; a layer is split only once the
layers before it are fixed, so that its pre-activation is affine on the node). A node is closed as

* a **partial leaf** when :math:`\min_D z'Pz \ge c` (the node does not meet the ellipsoid); or
* a **full leaf** (every neuron fixed, the network affine, :math:`N = c'z + c_0` on ``D``) when both
  violating pieces :math:`D \cap \{\pm(c'z + c_0) \ge \beta\}` have :math:`\min z'Pz \ge c`.

Each claim :math:`\min\{z'Pz : Mz \le m\} \ge c` carries multipliers ``y >= 0`` from the QP duals (or a
scaled Farkas vector when the piece is empty): by weak duality

.. math:: z'Pz \ge -m'y - \tfrac14 (M'y)' P^{-1} (M'y) \quad\text{on } \{Mz \le m\},

for *any* ``y >= 0``, so floating-point multipliers need no exact clean-up: the checker evaluates
the right-hand side exactly and compares it with ``c``. The tree is complete by construction
(every split has both children), which is what makes the union of leaves cover the box.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from verify.errors import SolverError
from verify.level.problem import LevelProblem
from verify.parallel import HOLE, Engine, InProcess, Shared, split_forest
from verify.parallel.engine import is_hole as _is_hole

log = logging.getLogger(__name__)

#: Safety factor on leaf bounds in floating point before a leaf is accepted (the exact check is the
#: kernel's). A leaf whose float bound is below ``level * (1 + LEAF_MARGIN)`` is split further when
#: it can be, so that exact re-evaluation has room. Larger is safer and may cost more leaves.
LEAF_MARGIN = 1e-10


class ProofError(SolverError):
    """The tree cannot be closed at the requested level: a piece has z'Pz below it."""

    def __init__(self, message: str, point: np.ndarray | None = None) -> None:
        super().__init__(message)
        self.point = point


@dataclass(frozen=True)
class InclusionTree:
    """The activation tree that proves the inclusion (its nodes and leaves, as data for the kernel)."""

    nodes: list[dict[str, Any]]
    leaves: int
    full_leaves: int
    qps: int


def _pre_affine(problem: LevelProblem, fixed: dict[tuple[int, int], bool], k: int, j: int) -> tuple[np.ndarray, float]:
    """Affine form (coefficients on z, constant) of neuron (k, j)'s pre-activation (k = number of
    hidden layers: the output), valid on nodes where the layers before k are fixed as in ``fixed``."""
    net, T = problem.network, problem.T
    Az = net.weights[0] @ T
    az = np.array(net.biases[0], dtype=float)
    for layer in range(1, k + 1):
        act = np.array([fixed[(layer - 1, i)] for i in range(len(az))], dtype=float)
        Az, az = net.weights[layer] @ (act[:, None] * Az), net.weights[layer] @ (act * az) + net.biases[layer]
    return Az[j], float(az[j])


def _farkas(M: np.ndarray, m: np.ndarray) -> np.ndarray | None:
    """y >= 0, sum y = 1, M'y = 0 minimising m'y (negative for an empty {Mz <= m})."""
    from verify.solvers.qp import solve_qp

    R, n = M.shape
    Aeq = np.vstack([M.T, np.ones((1, R))])
    rhs = np.concatenate([np.zeros(n), [1.0]])
    res = solve_qp(Aeq, rhs, rhs, Q=None, c=m, col_lower=np.zeros(R), col_upper=np.full(R, np.inf))
    if res.status != "optimal" or res.x is None or res.value >= 0:
        return None
    return np.maximum(res.x, 0.0)


def dual_bound(M: np.ndarray, m: np.ndarray, y: np.ndarray, Pinv: np.ndarray) -> float:
    """-m'y - 1/4 (M'y)'P^-1(M'y) in floating point (the kernel recomputes it exactly)."""
    g = M.T @ y
    return float(-m @ y - 0.25 * g @ Pinv @ g)


def _certify_piece(M: np.ndarray, m: np.ndarray, problem: LevelProblem, level: float, Pinv: np.ndarray) -> tuple[str, np.ndarray | None, float, np.ndarray | None]:
    """('closed', y, bound, None), or ('open', None, value, argmin) when min z'Pz on the piece is
    below the level with margin, or ('tight', y, bound, argmin) when it is closed but too close to
    certify robustly."""
    from verify.solvers.qp import solve_qp

    res = solve_qp(M, np.full(len(m), -np.inf), m, Q=2 * problem.P)
    if res.status == "infeasible":
        y = _farkas(M, m)
        if y is None:
            raise SolverError("inclusion proof: HiGHS reports an infeasible piece but no Farkas vector was found")
        my = float(m @ y)
        g = M.T @ y
        q = float(g @ Pinv @ g)
        t = 4.0 * max(level, 1.0) / (-my)
        if q > 0:
            t = min(t, 2.0 * (-my) / q)
        y = t * y
        return "closed", y, dual_bound(M, m, y, Pinv), None
    if res.status != "optimal" or res.x is None or res.row_dual is None:
        raise SolverError(f"inclusion proof: QP ended with status {res.status}")
    y = np.maximum(-res.row_dual, 0.0)
    b = dual_bound(M, m, y, Pinv)
    if b >= level * (1 + LEAF_MARGIN):
        return "closed", y, b, res.x
    if res.value < level * (1 - 1e-9):
        return "open", None, res.value, res.x
    return "tight", y, b, res.x


class _Setup:
    """The data every node of one inclusion tree needs (built once per process)."""

    def __init__(self, problem: LevelProblem, level: float) -> None:
        self.problem, self.level = problem, level
        net, T = problem.network, problem.T
        self.n = problem.n
        self.Pinv = np.linalg.inv(problem.P)
        self.widths = list(net.hidden_sizes)
        self.total = sum(self.widths)
        box_M = []
        box_m = []
        for i in range(net.n_inputs):
            box_M += [T[i], -T[i]]
            box_m += [problem.upper[i], -problem.lower[i]]
        self.box_M, self.box_m = np.array(box_M), np.array(box_m)


_Node = tuple[list[np.ndarray], list[float], dict[tuple[int, int], bool]]


def _explore(S: _Setup, item: tuple[list[_Node], float]) -> tuple[list[Any], list[tuple[list[_Node], float]]]:
    """Pre-order nodes of the subtrees of a forest of nodes (rows, rhs, fixed), at most ``budget``
    of them; what is left unexplored comes back as holes, each a forest
    (:meth:`verify.parallel.Engine.explore`). A piece that cannot be closed ends with an
    ``{"error": ...}`` entry (raised by the caller, first in pre-order)."""
    forest, budget = item
    problem, level, Pinv, n, widths = S.problem, S.level, S.Pinv, S.n, S.widths
    beta = problem.bound
    out: list[Any] = []
    stack: list[_Node] = forest[::-1]
    while stack:
        if len(out) >= budget:
            holes = split_forest(stack[::-1])
            out += [HOLE] * len(holes)
            return out, [(h, budget) for h in holes]
        rows, rhs, fixed = stack.pop()
        M = np.vstack([np.array(rows).reshape(-1, n), S.box_M])
        m = np.concatenate([np.array(rhs, dtype=float), S.box_m])
        state, y, b, zmin = _certify_piece(M, m, problem, level, Pinv)
        if state == "closed":
            out.append({"y": y.tolist()})  # type: ignore[union-attr]
            continue
        if len(fixed) == S.total:
            leaf: dict[str, Any] = {}
            c, c0 = _pre_affine(problem, fixed, len(widths), 0)
            for s, key in ((1.0, "y+"), (-1.0, "y-")):
                Mo = np.vstack([M, -s * c[None, :]])
                mo = np.concatenate([m, [s * c0 - beta]])
                st, yo, bo, zo = _certify_piece(Mo, mo, problem, level, Pinv)
                if st == "open":
                    out.append({"error": (f"inclusion proof: the violating piece (sign {int(s):+d}) has z'Pz = {bo:.10g} < level {level:.10g}", zo)})
                    return out, []
                if st == "tight" and bo < level:
                    out.append({"error": (f"inclusion proof: piece (sign {int(s):+d}) bound {bo:.12g} does not clear level {level:.12g}", zo)})
                    return out, []
                leaf[key] = yo.tolist()  # type: ignore[union-attr]
            out.append(leaf)
            continue
        # split: the first unfixed neuron of the lowest unfixed layer, preferring one whose
        # hyperplane crosses the ellipsoid E(P, level)
        k = next(kk for kk in range(len(widths)) if any((kk, jj) not in fixed for jj in range(widths[kk])))
        cands = [jj for jj in range(widths[k]) if (k, jj) not in fixed]
        best_j, best_score = cands[0], -math.inf
        for jj in cands:
            a, alpha = _pre_affine(problem, fixed, k, jj)
            r = math.sqrt(max(level, 0.0) * max(float(a @ Pinv @ a), 0.0))
            score = r - abs(alpha)  # > 0: the hyperplane crosses the ellipsoid
            if zmin is not None:
                score = max(score, -abs(float(a @ zmin + alpha)))
            if score > best_score:
                best_j, best_score = jj, score
        a, alpha = _pre_affine(problem, fixed, k, best_j)
        out.append({"split": [k, best_j]})
        stack.append((rows + [-a], rhs + [alpha], {**fixed, (k, best_j): True}))
        stack.append((rows + [a], rhs + [-alpha], {**fixed, (k, best_j): False}))
    return out, []


#: Nodes of one piece of an inclusion tree on a parallel engine (about 0.2-0.5 s of work); in
#: process the tree is one piece.
PIECE_NODES = 200


def build_inclusion_tree(
    problem: LevelProblem,
    level: float,
    *,
    max_nodes: int = 200000,
    progress: Callable[[float], None] | None = None,
    engine: Engine | None = None,
) -> InclusionTree:
    """Build the pre-order activation tree proving ``E(P, level)`` avoids every violating piece
    inside the workspace box (the workspace faces are checked in closed form by the kernel).

    ``engine`` explores the tree by pieces (:meth:`verify.parallel.Engine.explore`; default in
    process); the tree is the same on any engine.

    Raises :class:`ProofError` with the offending point if some piece has ``min z'Pz < level``
    (the first such piece in pre-order), :class:`SolverError` if the tree has more than
    ``max_nodes`` nodes before it.
    """
    eng = engine if engine is not None else InProcess()
    setup = _Setup(problem, level)
    shared = Shared.of(setup, _Setup, problem, level)

    def step(done: int, total: int) -> None:
        if progress is not None:
            progress(min(0.99, done / max(total, 1)))

    root: _Node = ([], [], {})
    if isinstance(eng, InProcess):  # one piece, stopped where the node budget ends
        entries, _ = _explore(setup, ([root], max_nodes))
    else:
        # the pre-order count decides, as in process; a run that explores four times the budget
        # (pieces after an unclosable one are explored too) gives up
        try:
            entries = eng.explore(_explore, shared, [([root], PIECE_NODES)], progress=step, limit=4 * max_nodes)[0]
        except SolverError:
            raise SolverError(f"inclusion proof: more than {max_nodes} nodes; giving up (inconclusive)") from None
    nodes: list[dict[str, Any]] = []
    leaves = full = 0
    for k, e in enumerate(entries):
        if k >= max_nodes or _is_hole(e):
            raise SolverError(f"inclusion proof: more than {max_nodes} nodes; giving up (inconclusive)")
        if "error" in e:
            message, point = e["error"]
            raise ProofError(message, point)
        nodes.append(e)
        if "split" not in e:
            leaves += 1
            full += "y" not in e
    qps = len(nodes) + 2 * full
    return InclusionTree(nodes=nodes, leaves=leaves, full_leaves=full, qps=qps)
