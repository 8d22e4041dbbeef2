r"""The level by the MIQP of eq:InvarianceMIQP over the big-M encoding, with no use of the regions.

Best-first branch and bound over the activation binaries with convex QP relaxations solved by
HiGHS (:class:`verify.solvers.qp.QPModel`; HiGHS has no MIQP). Pre-activation bounds are
intersected with the ellipsoid of the incumbent level (:func:`layer_bounds`; no optimum lies
outside it), which fixes many neurons; the first incumbent is the better of the workspace faces
and a ray-cast violating point (:func:`ray_incumbent`).
"""

from __future__ import annotations

import heapq
import math
import time
from typing import Any

import numpy as np

from verify.errors import SolverError
from verify.level.problem import LevelProblem
from verify.level.result import LevelResult, best_face, check_origin, finish
from verify.numeric import tolerances as tol
from verify.numeric.tolerances import BIGM_PAD

__all__ = ["layer_bounds", "level_miqp", "ray_incumbent"]


def layer_bounds(problem: LevelProblem, cap: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Pre-activation bounds of every hidden layer over box ∩ {z'Pz <= cap}, padded outward.

    Parameters
    ----------
    problem
        The level problem.
    cap
        The incumbent level (``inf``: the box alone).

    Returns
    -------
    list of (numpy.ndarray, numpy.ndarray)
        Lower and upper bounds per hidden layer.
    """
    from verify.bounds.interval import interval_bounds

    net, T = problem.network, problem.T
    base = interval_bounds(net, problem.lower, problem.upper)
    layers = [(np.array(l, dtype=float), np.array(u, dtype=float)) for l, u in zip(base.lower, base.upper)]
    if math.isfinite(cap):
        Pinv = np.linalg.inv(problem.P)
        W0 = net.weights[0] @ T
        r = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", W0, Pinv, W0), 0.0) * cap)
        pad = BIGM_PAD * (1.0 + np.abs(net.biases[0]) + r)
        l0 = np.maximum(layers[0][0], net.biases[0] - r - pad)
        u0 = np.minimum(layers[0][1], net.biases[0] + r + pad)
        layers[0] = (l0, u0)
        # propagate the (possibly tighter) first-layer bounds by interval arithmetic
        lo, hi = np.maximum(l0, 0), np.maximum(u0, 0)
        for k in range(1, len(layers)):
            W, b = net.weights[k], net.biases[k]
            Wp, Wn = np.maximum(W, 0), np.minimum(W, 0)
            ll, uu = Wp @ lo + Wn @ hi + b, Wp @ hi + Wn @ lo + b
            pad = BIGM_PAD * (1.0 + np.abs(ll) + np.abs(uu))
            l = np.maximum(layers[k][0], ll - pad)
            u = np.minimum(layers[k][1], uu + pad)
            layers[k] = (l, u)
            lo, hi = np.maximum(l, 0), np.maximum(u, 0)
    return layers


def ray_incumbent(problem: LevelProblem, *, directions: int = 512, seed: int = 0,
                   steps: int = 40) -> tuple[float, np.ndarray, dict[str, Any]] | None:
    """A violating point found by casting rays from the origin (forward passes only, no use of
    the region enumeration): along each direction, the smallest scale at which the network leaves
    the tightened bound inside the workspace, by bisection. Its z'Pz is an upper bound on the level
    (an incumbent) that lets the branch and bound intersect neuron bounds with a smaller ellipsoid.

    Parameters
    ----------
    problem
        The level problem.
    directions
        Number of seeded random directions.
    seed
        Seed of the directions.
    steps
        Bisection steps per direction.

    Returns
    -------
    (float, numpy.ndarray, dict) or None
        ``(z'Pz, z, active)`` of the best violating point, or ``None`` if no ray finds one.
    """
    rng = np.random.default_rng(seed)
    n, T, beta = problem.n, problem.T, problem.bound
    L = np.linalg.cholesky(np.linalg.inv(problem.P))
    D = rng.normal(size=(directions, n))
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    Z = D @ L.T  # z'Pz = 1 on each row
    X = Z @ T.T
    with np.errstate(divide="ignore", invalid="ignore"):
        up = np.where(X > 0, problem.upper / X, np.where(X < 0, problem.lower / X, np.inf))
    t_face = np.min(up, axis=1)  # scale at which the ray leaves the workspace
    ok = np.isfinite(t_face)
    if not np.any(ok):
        return None
    Z, X, t_face = Z[ok], X[ok], t_face[ok]
    out = np.abs(problem.network.forward(X * t_face[:, None])) >= beta
    if not np.any(out):
        return None
    Z, X, hi = Z[out], X[out], t_face[out]
    lo = np.zeros_like(hi)
    for _ in range(steps):
        mid = (lo + hi) / 2
        bad = np.abs(problem.network.forward(X * mid[:, None])) >= beta
        hi = np.where(bad, mid, hi)
        lo = np.where(bad, lo, mid)
    k = int(np.argmin(hi))
    z = Z[k] * hi[k]
    y = float(problem.network.forward(T @ z))
    if abs(y) < beta:  # bisection ends on the violating side; guard against rounding
        return None
    return float(z @ problem.P @ z), z, {"kind": "network", "sign": 1 if y > 0 else -1, "source": "ray"}


def level_miqp(problem: LevelProblem, *, time_limit: float | None = None, node_limit: int = 200000,
               prune_rtol: float = tol.LEVEL_PRUNE_RTOL, integral_tol: float = tol.LEVEL_INTEGRAL_TOL) -> LevelResult:
    """The level by exact branch and bound over the big-M encoding (eq:InvarianceMIQP).

    The initial incumbent is the better of the closed-form workspace faces and a ray-cast violating
    point (:func:`ray_incumbent`); every optimum lies in the ellipsoid of the incumbent, which
    tightens the big-M bounds and fixes many neurons before branching.

    Parameters
    ----------
    problem
        The level problem.
    time_limit
        Seconds; ``None`` for none.
    node_limit
        Branch-and-bound nodes.
    prune_rtol
        A node whose bound is within this (relative) of the incumbent is pruned.
    integral_tol
        A relaxed binary within this of 0 or 1 counts as integral (the leaf is then re-solved
        with the binaries fixed).

    Returns
    -------
    LevelResult
        ``method='miqp'``.

    Raises
    ------
    SolverError
        The budget ran out (a limit is never a level) or a relaxation failed without a free binary.
    """
    from verify.solvers.qp import QPModel

    t0 = time.perf_counter()
    check_origin(problem)
    best_val, best_z, best_active = best_face(problem)
    ray = ray_incumbent(problem)
    if ray is not None and ray[0] < best_val:
        best_val, best_z, best_active = ray
    net, T, P, beta, n = problem.network, problem.T, problem.P, problem.bound, problem.n
    layers = layer_bounds(problem, best_val)
    widths = [len(l) for l, _ in layers]
    # column layout: z (n) | h per hidden neuron | delta per unstable neuron
    h_off = np.cumsum([n] + widths[:-1]).tolist()
    unstable = [(k, j) for k, (l, u) in enumerate(layers) for j in range(len(l)) if l[j] < 0 < u[j]]
    d_col = {kj: n + sum(widths) + i for i, kj in enumerate(unstable)}
    N = n + sum(widths) + len(unstable)
    rows: list[np.ndarray] = []
    rl: list[float] = []
    ru: list[float] = []
    col_lo = np.full(N, -np.inf)
    col_hi = np.full(N, np.inf)

    def row() -> np.ndarray:
        return np.zeros(N)

    d = net.n_inputs
    for i in range(d):  # workspace box on the network inputs
        r = row()
        r[:n] = T[i]
        rows.append(r)
        rl.append(problem.lower[i])
        ru.append(problem.upper[i])
    for k, (l, u) in enumerate(layers):
        W, b = net.weights[k], net.biases[k]
        for j in range(len(l)):
            hc = h_off[k] + j
            pre = row()  # coefficients of W_kj . prev (without bias)
            if k == 0:
                pre[:n] = W[j] @ T
            else:
                pre[h_off[k - 1]: h_off[k - 1] + widths[k - 1]] = W[j]
            if u[j] <= 0:  # stably inactive
                col_lo[hc], col_hi[hc] = 0.0, 0.0
                continue
            if l[j] >= 0:  # stably active: h = pre + b
                r = -pre
                r[hc] = 1.0
                rows.append(r)
                rl.append(b[j])
                ru.append(b[j])
                col_lo[hc], col_hi[hc] = max(0.0, l[j]), u[j]
                continue
            col_lo[hc], col_hi[hc] = 0.0, u[j]
            dc = d_col[(k, j)]
            col_lo[dc], col_hi[dc] = 0.0, 1.0
            r = -pre
            r[hc] = 1.0  # h - pre >= b
            rows.append(r)
            rl.append(b[j])
            ru.append(np.inf)
            r = -pre
            r[hc] = 1.0
            r[dc] = -l[j]  # h - pre - l*delta <= b - l
            rows.append(r)
            rl.append(-np.inf)
            ru.append(b[j] - l[j])
            r = row()
            r[hc] = 1.0
            r[dc] = -u[j]  # h - u*delta <= 0
            rows.append(r)
            rl.append(-np.inf)
            ru.append(0.0)
    out_row = row()
    last = len(layers) - 1
    out_row[h_off[last]: h_off[last] + widths[last]] = net.weights[-1][0]
    b_out = float(net.biases[-1][0])
    rows.append(out_row)
    rl.append(beta - b_out)  # replaced per sign below
    ru.append(np.inf)
    if math.isfinite(best_val):
        # no point with z'Pz below the incumbent lies outside the ellipsoid's bounding box;
        # bounding the free z columns also steadies HiGHS's QP solver
        half = np.sqrt(best_val * np.diag(np.linalg.inv(P))) * (1 + 1e-9) + 1e-12
        col_lo[:n], col_hi[:n] = -half, half
    A = np.vstack(rows)
    d_cols = np.array([d_col[kj] for kj in unstable], dtype=np.int32)
    nodes = 0
    solver_errors = 0
    timed_out = False
    for sgn in (1.0, -1.0):
        A[-1] = sgn * out_row
        rl[-1] = beta - sgn * b_out
        model = QPModel(A, rl, ru, col_lo, col_hi, Q=2 * P)
        heap: list[tuple[float, int, tuple[float, ...], tuple[float, ...]]] = []
        tie = 0
        heapq.heappush(heap, (0.0, tie, tuple([0.0] * len(d_cols)), tuple([1.0] * len(d_cols))))
        while heap:
            lb, _, lo_b, hi_b = heapq.heappop(heap)
            if lb >= best_val * (1 - prune_rtol):
                continue
            if time_limit is not None and time.perf_counter() - t0 > time_limit:
                timed_out = True
                break
            if nodes >= node_limit:
                timed_out = True
                break
            nodes += 1
            model.set_col_bounds(d_cols, lo_b, hi_b)
            res = model.solve()
            if res.status == "infeasible":
                continue
            if res.status != "optimal" or res.x is None:
                free = [i for i in range(len(d_cols)) if lo_b[i] != hi_b[i]]
                if res.status not in ("error", "iteration_limit") or not free:
                    raise SolverError(f"level (miqp): QP relaxation ended with status {res.status}")
                # HiGHS's QP solver occasionally fails on a relaxation; without a bound the node
                # cannot be pruned, so branch on a free binary and keep the parent's bound
                solver_errors += 1
                for v in (0.0, 1.0):
                    lo_c, hi_c = list(lo_b), list(hi_b)
                    lo_c[free[0]] = hi_c[free[0]] = v
                    tie += 1
                    heapq.heappush(heap, (lb, tie, tuple(lo_c), tuple(hi_c)))
                continue
            if res.value >= best_val * (1 - prune_rtol):
                continue
            x = res.x
            dv = x[d_cols] if len(d_cols) else np.zeros(0)
            frac = np.abs(dv - np.round(dv))
            if len(dv) == 0 or frac.max() <= integral_tol:
                rounded = np.round(dv)
                if len(dv) and np.any(np.asarray(lo_b) != np.asarray(hi_b)):
                    model.set_col_bounds(d_cols, rounded, rounded)
                    res2 = model.solve()
                    if res2.status != "optimal" or res2.x is None:
                        continue
                    x, val = res2.x, res2.value
                else:
                    val = res.value
                if val < best_val:
                    best_val, best_z = val, x[:n].copy()
                    pattern = []
                    for k, (l, u) in enumerate(layers):
                        for j in range(len(l)):
                            pattern.append("1" if (u[j] > 0 and (l[j] >= 0 or rounded[unstable.index((k, j))] > 0.5)) else "0")
                    best_active = {"kind": "network", "sign": int(sgn), "pattern": "".join(pattern)}
                continue
            # branch on the binary whose relaxed ReLU is most violated (h - max(pre, 0), weighted
            # by the neuron's output weight where it feeds the output directly); ties and zero
            # violations fall back to the most fractional binary
            score = np.zeros(len(unstable))
            for ui, (k, j) in enumerate(unstable):
                if frac[ui] <= integral_tol:
                    continue
                prev = T @ x[:n] if k == 0 else x[h_off[k - 1]: h_off[k - 1] + widths[k - 1]]
                pre = float(net.weights[k][j] @ prev + net.biases[k][j])
                viol = x[h_off[k] + j] - max(pre, 0.0)
                wgt = abs(float(net.weights[-1][0][j])) if k == last else 1.0
                score[ui] = viol * wgt
            i = int(np.argmax(score)) if score.max() > 1e-12 else int(np.argmax(frac))
            for v in (0.0, 1.0):
                lo_c = list(lo_b)
                hi_c = list(hi_b)
                lo_c[i] = hi_c[i] = v
                tie += 1
                heapq.heappush(heap, (res.value, tie, tuple(lo_c), tuple(hi_c)))
        if timed_out:
            break
    if timed_out:
        raise SolverError(f"level (miqp): budget exhausted after {nodes} nodes; the level is not proven optimal")
    return finish(problem, best_val, best_z, best_active, "miqp", t0,
                   {"nodes": nodes, "binaries": len(unstable), "hidden": int(sum(widths)),
                    "relaxation_errors": solver_errors})
