"""Benchmark: the invariant level by per-region QPs (level_qp) against the big-M MIQP (level_miqp).

A Quad1D-like problem: n = 3 Brunovsky chain, the paper's P, K = -B'P = -[0.394, 0.797, 1.290],
network inputs (z2, z3, v) on the workspace |z2| <= 3.2, |z3| <= 2.3, |v| <= 1.6, u_bar = 0.1745.
The networks are train-free, one hidden layer of width 5 ... 32, weights and biases seeded
N(0, 1) / sqrt(fan_in). The output layer is rescaled so that the network behaves like phi_u: its
output bias makes N(0) = 0, and its scale makes the sampled max of |N| over the ellipsoid that
touches the nearest workspace face, E(P, c_face), equal to 2 u_bar (typical outputs ~0.1). Then,
with the tightened bound beta = u_bar - epsilon < 2 u_bar, a sampled point of E(P, c_face) violates
the network constraint, so the level is below c_face and set by the NETWORK piece, not a face;
every row prints the active piece to show it.

Timed, with time.perf_counter after a warm-up (imports and one tiny solve of each method excluded):

``enum``   :func:`verify.regions.enumerate_regions` on the workspace;
``qp``     the whole level_qp: enumeration + the per-region QPs (``qp-only`` without enumeration);
``miqp``   the whole level_miqp call: bound tightening, big-M model, branch and bound.

``fallbk`` counts HiGHS QP solves that failed (cycling / solve error on the fresh retries too) and
were re-solved by the Clarabel fallback in :mod:`verify.solvers.qp`; it is counted by wrapping the
fallback (the results are unchanged). ``rel.diff`` is |qp - miqp| / max(qp, miqp).
The optional SCIP column solves the same big-M MIQP with SCIP (pyscipopt) when installed.

Usage::

    .venv/bin/python bench/bench_level.py [--quick] [--widths 5 8 12 16 24 32] [--seeds 0 1 2]
        [--epsilon 0.02] [--miqp-time-limit 15]

Timings are wall-clock on a shared machine: noisy. Not a test. The issue's target: the MIQP at 32
neurons in <= 1 s.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from verify.errors import SolverError
from verify.gains import brunovsky
from verify.level import LevelProblem, LevelResult, level_miqp, level_qp, workspace_faces
from verify.solvers import qp as qp_module
from verify.network import ReluNetwork
from verify.regions import enumerate_regions

INPUTS = ("z2", "z3", "v")
P_PAPER = np.array([[0.214, 0.307, 0.394], [0.307, 0.728, 0.797], [0.394, 0.797, 1.290]])
K_PAPER = -P_PAPER[2]  # -B'P with B = e3
LOWER = np.array([-3.2, -2.3, -1.6])
UPPER = -LOWER
U_BAR = 0.1745
KAPPA = 0.01
#: Sampled max |N| over E(P, c_face) after rescaling, in units of u_bar.
PEAK_OVER_UBAR = 2.0
SAMPLES = 20000
TARGET_WIDTH, TARGET_SECONDS = 32, 1.0


# ------------------------------------------------------------------------------------------------
def _face_level() -> float:
    A, B = brunovsky(3)
    probe = LevelProblem(network=_raw_net(1, 0), lower=LOWER, upper=UPPER, A=A, B=B, K=K_PAPER, P=P_PAPER,
                         kappa=KAPPA, epsilon=0.0, u_bar=U_BAR)
    return min(f[0] for f in workspace_faces(probe))


def _raw_net(width: int, seed: int) -> ReluNetwork:
    rng = np.random.default_rng(seed)
    W0 = rng.normal(size=(width, 3)) / np.sqrt(3)
    b0 = rng.normal(size=width) / np.sqrt(3)
    W1 = rng.normal(size=(1, width)) / np.sqrt(width)
    b1 = rng.normal(size=1) / np.sqrt(width)
    return ReluNetwork(INPUTS, (W0, W1), (b0, b1))


def _ellipsoid_samples(c: float, m: int, seed: int) -> np.ndarray:
    """Uniform samples of E(P, c) mapped to network inputs (z2, z3, Kz)."""
    rng = np.random.default_rng(10_000 + seed)
    u = rng.normal(size=(m, 3))
    u *= (rng.uniform(size=(m, 1)) ** (1 / 3)) / np.linalg.norm(u, axis=1, keepdims=True)
    L = np.linalg.cholesky(P_PAPER)  # P = L L'; z = sqrt(c) L^{-T} u has z'Pz = c |u|^2
    Z = np.sqrt(c) * np.linalg.solve(L.T, u.T).T
    return np.column_stack([Z[:, 1], Z[:, 2], Z @ K_PAPER])


def make_net(width: int, seed: int, c_face: float) -> ReluNetwork:
    """Seeded random net, output rescaled phi_u-like: N(0) = 0, sampled max |N| on E(P, c_face) = 2 u_bar."""
    raw = _raw_net(width, seed)
    W0, W1 = raw.weights
    b0 = raw.biases[0]
    X = _ellipsoid_samples(c_face, SAMPLES, seed)
    H = np.maximum(X @ W0.T + b0, 0.0) @ W1[0]
    h0 = float(np.maximum(b0, 0.0) @ W1[0])
    s = PEAK_OVER_UBAR * U_BAR / float(np.max(np.abs(H - h0)))
    return ReluNetwork(INPUTS, (W0, W1 * s), (b0, np.array([-h0 * s])))


def make_problem(net: ReluNetwork, epsilon: float) -> LevelProblem:
    A, B = brunovsky(3)
    return LevelProblem(network=net, lower=LOWER, upper=UPPER, A=A, B=B, K=K_PAPER, P=P_PAPER, kappa=KAPPA,
                        epsilon=epsilon, u_bar=U_BAR, model="quad1d-like")


# ------------------------------------------------------------------------------------------------
class FallbackCounter:
    """Counts Clarabel fallbacks of :class:`verify.solvers.qp.QPModel` (wraps, does not change them)."""

    def __init__(self) -> None:
        self.count = 0
        self._orig = qp_module.QPModel._solve_clarabel
        counter = self

        def wrapped(model: Any) -> Any:
            counter.count += 1
            return counter._orig(model)

        qp_module.QPModel._solve_clarabel = wrapped  # type: ignore[method-assign,assignment]

    def take(self) -> int:
        n, self.count = self.count, 0
        return n


def scip_level(problem: LevelProblem, time_limit: float) -> tuple[float, float] | None:
    """The level by SCIP on the big-M MIQP (interval big-M bounds, each sign of the output; the
    workspace faces in closed form), z'Pz re-evaluated at SCIP's optimum; ``None`` when pyscipopt
    is missing. Returns (level, seconds)."""
    try:
        import pyscipopt
    except ImportError:
        return None
    from verify.bounds import interval_bounds

    t0 = time.perf_counter()
    net, T, P, beta = problem.network, problem.T, problem.P, problem.bound
    nb = interval_bounds(net, problem.lower, problem.upper)
    lo1, up1 = np.asarray(nb.lower[0], dtype=float), np.asarray(nb.upper[0], dtype=float)
    W0, b0 = net.weights[0], net.biases[0]
    w1, b1 = net.weights[1][0], float(net.biases[1][0])
    best = min(f[0] for f in workspace_faces(problem))
    for sgn in (1.0, -1.0):
        m = pyscipopt.Model()
        m.hideOutput()
        m.setParam("limits/time", time_limit)
        m.setParam("limits/gap", 0.0)
        m.setParam("limits/absgap", 0.0)
        m.setParam("numerics/feastol", 1e-9)
        z = [m.addVar(lb=None, ub=None, name=f"z{i}") for i in range(3)]
        for i in range(3):
            m.addCons(pyscipopt.quicksum(T[i, j] * z[j] for j in range(3)) >= problem.lower[i])
            m.addCons(pyscipopt.quicksum(T[i, j] * z[j] for j in range(3)) <= problem.upper[i])
        h = []
        for j in range(len(b0)):
            pre = pyscipopt.quicksum(float((W0[j] @ T)[k]) * z[k] for k in range(3)) + float(b0[j])
            hj = m.addVar(lb=0.0, ub=max(0.0, float(up1[j])))
            if up1[j] <= 0:
                m.addCons(hj == 0)
            elif lo1[j] >= 0:
                m.addCons(hj == pre)
            else:
                d = m.addVar(vtype="B")
                m.addCons(hj >= pre)
                m.addCons(hj <= pre - float(lo1[j]) * (1 - d))
                m.addCons(hj <= float(up1[j]) * d)
            h.append(hj)
        m.addCons(sgn * (pyscipopt.quicksum(float(w1[j]) * h[j] for j in range(len(h))) + b1) >= beta)
        t = m.addVar(lb=0.0, ub=None)
        m.addCons(pyscipopt.quicksum(float(P[i, k]) * z[i] * z[k] for i in range(3) for k in range(3)) <= t)
        m.setObjective(t, "minimize")
        m.optimize()
        if m.getStatus() == "optimal":
            zs = np.array([m.getVal(v) for v in z])
            best = min(best, float(zs @ P @ zs))  # re-evaluated at SCIP's point
        elif m.getStatus() != "infeasible":
            raise SolverError(f"SCIP ended with status {m.getStatus()}")
    return best, time.perf_counter() - t0


def _describe(active: dict[str, Any]) -> str:
    if active.get("kind") == "network":
        return f"network{active['sign']:+d}"
    return f"face {active.get('input')}={active.get('value')}"


def warm_up(epsilon: float, c_face: float) -> None:
    """Imports and first solves (HiGHS, Clarabel, region enumeration) outside the timings."""
    import clarabel  # noqa: F401  (imported lazily by the QP fallback)

    pr = make_problem(make_net(4, 99, c_face), epsilon)
    level_qp(pr)
    level_miqp(pr)
    scip_level(pr, 5.0)


def run_one(width: int, seed: int, epsilon: float, c_face: float, time_limit: float, fb: FallbackCounter,
            scip: bool) -> dict[str, Any]:
    pr = make_problem(make_net(width, seed, c_face), epsilon)
    t = time.perf_counter()
    regions = enumerate_regions(pr.network, pr.lower, pr.upper)
    t_enum = time.perf_counter() - t
    t = time.perf_counter()
    q: LevelResult = level_qp(pr, regions=regions)
    t_qp_only = time.perf_counter() - t
    fb.take()
    row: dict[str, Any] = {"width": width, "seed": seed, "regions": len(regions), "enum": t_enum,
                           "qp_only": t_qp_only, "qp": t_enum + t_qp_only, "level": q.level,
                           "active": _describe(dict(q.active)), "network_active": q.active.get("kind") == "network"}
    t = time.perf_counter()
    try:
        m = level_miqp(pr, time_limit=time_limit)
        row.update(miqp=time.perf_counter() - t, nodes=m.stats["nodes"], binaries=m.stats["binaries"],
                   miqp_level=m.level, rel=abs(q.level - m.level) / max(q.level, m.level), timeout=False)
    except SolverError:
        row.update(miqp=time.perf_counter() - t, nodes=None, binaries=None, miqp_level=None, rel=None, timeout=True)
    row["fallbacks"] = fb.take()
    if scip:
        s = scip_level(pr, time_limit)
        if s is not None:
            row["scip_level"], row["scip"] = s
            row["scip_rel"] = abs(q.level - s[0]) / max(q.level, s[0])
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="widths 5 16 32, one seed, 10 s MIQP budget")
    ap.add_argument("--widths", type=int, nargs="+", default=[5, 8, 12, 16, 24, 32])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--epsilon", type=float, default=0.02)
    ap.add_argument("--miqp-time-limit", type=float, default=15.0,
                    help="budget of one level_miqp call (seconds); beyond it the row says 'budget'")
    args = ap.parse_args(argv)
    if args.quick:
        args.widths, args.seeds, args.miqp_time_limit = [5, 16, 32], [0], 10.0

    try:
        import pyscipopt  # noqa: F401
        scip = True
    except ImportError:
        scip = False
        print("SCIP not installed: the SCIP cross-check column is skipped")
    t_start = time.perf_counter()
    c_face = _face_level()
    warm_up(args.epsilon, c_face)
    fb = FallbackCounter()
    print(f"Quad1D-like level problem: paper P, K = -B'P, workspace |z2|<=3.2 |z3|<=2.3 |v|<=1.6, "
          f"u_bar {U_BAR}, epsilon {args.epsilon} (beta {U_BAR - args.epsilon:.4f})")
    print(f"nearest workspace face level c_face = {c_face:.6f}; nets scaled to sampled max |N| = "
          f"{PEAK_OVER_UBAR:g} u_bar on E(P, c_face); MIQP budget {args.miqp_time_limit:g} s per call")
    head = (f"{'width':>5} {'seed':>4} {'regions':>7} {'enum s':>7} {'qp s':>7} {'miqp s':>8} {'nodes':>6} "
            f"{'bins':>4} {'fallbk':>6} {'level':>10} {'active':>10} {'rel.diff':>8} {'miqp/qp':>7}")
    if scip:
        head += f" {'scip s':>7} {'scip rel':>8}"
    print(head)
    rows = []
    for w in args.widths:
        for s in args.seeds:
            r = run_one(w, s, args.epsilon, c_face, args.miqp_time_limit, fb, scip)
            rows.append(r)
            miqp = f">{args.miqp_time_limit:g} bud" if r["timeout"] else f"{r['miqp']:.3f}"
            nodes = "-" if r["nodes"] is None else str(r["nodes"])
            bins = "-" if r["binaries"] is None else str(r["binaries"])
            rel = "-" if r["rel"] is None else f"{r['rel']:.1e}"
            ratio = f"{r['miqp'] / r['qp']:.1f}" + ("+" if r["timeout"] else "")
            line = (f"{w:>5} {s:>4} {r['regions']:>7} {r['enum']:>7.3f} {r['qp']:>7.3f} {miqp:>8} {nodes:>6} "
                    f"{bins:>4} {r['fallbacks']:>6} {r['level']:>10.6f} {r['active']:>10} {rel:>8} {ratio:>7}")
            if scip:
                line += f" {r.get('scip', float('nan')):>7.3f} {r.get('scip_rel', float('nan')):>8.1e}"
            print(line, flush=True)
    print("\nmedians per width (miqp median over the solved calls; 'budget' = calls over the budget)")
    print(f"{'width':>5} {'qp s':>7} {'miqp s':>8} {'budget':>6} {'miqp/qp':>7} {'max rel':>8} {'network':>7}")
    for w in args.widths:
        rs = [r for r in rows if r["width"] == w]
        solved = [r for r in rs if not r["timeout"]]
        qp_med = statistics.median(r["qp"] for r in rs)
        mi_med = statistics.median(r["miqp"] for r in solved) if solved else float("nan")
        rels = [r["rel"] for r in solved]
        print(f"{w:>5} {qp_med:>7.3f} {mi_med:>8.3f} {len(rs) - len(solved):>6} {mi_med / qp_med:>7.1f} "
              f"{(max(rels) if rels else float('nan')):>8.1e} {sum(r['network_active'] for r in rs):>4}/{len(rs)}")
    at = [r for r in rows if r["width"] == TARGET_WIDTH]
    if at:
        worst = max(r["miqp"] for r in at)
        met = all(not r["timeout"] and r["miqp"] <= TARGET_SECONDS for r in at)
        print(f"\ntarget (issue): MIQP at {TARGET_WIDTH} neurons <= {TARGET_SECONDS:g} s: "
              f"{'met' if met else 'NOT met'} (worst call {worst:.2f} s"
              f"{', over budget' if any(r['timeout'] for r in at) else ''})")
    if not all(r["network_active"] for r in rows):
        print("note: some rows are set by a workspace face, not the network")
    print(f"total {time.perf_counter() - t_start:.1f} s (2 shared cores: timings noisy)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
