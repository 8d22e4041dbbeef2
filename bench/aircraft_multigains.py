"""The paper's Fig. AirCraftMultigains: invariant ellipsoids of the aircraft model for several LMI gains.

For the aircraft longitudinal model with its shipped network (``models/aircraft/network.json``):
the certified epsilon (:func:`verify.epsilon.certify_epsilon`, once), then for every LMI preset
of ``models/aircraft/gains.toml`` (``lmi_k0.01``, ``lmi_k0.1``, ``lmi_k0.5``, ``lmi_k1``: eq:LMIGainPara
with max log det Upsilon, checked equal to :func:`verify.gains.lmi_gain`) the level by per-region
QPs (:func:`verify.level.qp.level_qp`), cross-checked by the MIQP (:func:`verify.level.miqp.level_miqp`),
the active piece, and the ellipsoid's area ``pi c / sqrt(det P)`` (2-D volume) and extents
``sqrt(c (P^-1)_ii)``. These are the floating-point levels of the pipeline's step 3, before the
back-off and the proof (``verify certify aircraft --gain NAME`` makes a certificate).

The figure (``reports/aircraft_multigains.png``, when matplotlib is importable) draws each
ellipsoid in (z1, z2) with the boundary of its tightened network constraint
``|N(z1, Kz)| = u_bar/u_scale - epsilon`` (dashed, same colour) and the workspace bounds of z1.

Usage::

    .venv/bin/python bench/aircraft_multigains.py [--no-figure] [--out reports/aircraft_multigains.png]

Timings are wall-clock on a shared machine: noisy. Not a test.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from verify.epsilon import certify_epsilon
from verify.gains import list_gains, lmi_gain, load_gain
from verify.level import LevelProblem, level_miqp, level_qp
from verify.model import load_model
from verify.network import load_network


def _describe(active: dict[str, Any]) -> str:
    if active.get("kind") == "network":
        return f"network (sign {active['sign']:+d})"
    return f"workspace {active.get('input')} {active.get('side')} = {active.get('value')}"


def figure(rows: list[dict[str, Any]], net: Any, beta: float, lower: np.ndarray, upper: np.ndarray, out: Path) -> str:
    """Draw the ellipsoids; returns a message (saved, or why not)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return "matplotlib not importable: figure skipped"
    fig, ax = plt.subplots(figsize=(7.5, 5.0))
    ext2 = max(r["extent"][1] for r in rows) * 1.35
    ext1 = float(upper[0]) * 1.15
    g1, g2 = np.meshgrid(np.linspace(-ext1, ext1, 500), np.linspace(-ext2, ext2, 500))
    Z = np.column_stack([g1.ravel(), g2.ravel()])
    th = np.linspace(0, 2 * np.pi, 400)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for r, col in zip(rows, colours):
        P, K, c = r["P"], r["K"], r["level"]
        L = np.linalg.cholesky(P)
        pts = np.sqrt(c) * np.linalg.solve(L.T, np.vstack([np.cos(th), np.sin(th)]))
        ax.plot(pts[0], pts[1], color=col, lw=2, label=f"kappa = {r['kappa']:g} (c = {c:.3g})")
        X = np.column_stack([Z[:, 0], Z @ K])
        y = np.abs(net.forward(X)).reshape(g1.shape)
        outside = np.any((X < lower) | (X > upper), axis=1).reshape(g1.shape)
        y[outside] = np.nan  # the constraint only matters on the workspace
        ax.contour(g1, g2, y, levels=[beta], colors=[col], linestyles="--", linewidths=1)
    for x in (lower[0], upper[0]):
        ax.axvline(float(x), color="k", lw=0.8, ls=":")
    ax.set_xlim(-ext1, ext1)
    ax.set_ylim(-ext2, ext2)
    ax.set_xlabel("z1 (angle of attack, rad)")
    ax.set_ylabel("z2 (rad/s)")
    ax.set_title("Aircraft: invariant ellipsoids per LMI gain\n"
                 "dashed: |N(z1, Kz)| = u_bar/u_scale - epsilon on the workspace; dotted: workspace z1", fontsize=10)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=130)
    plt.close(fig)
    return f"figure saved to {out}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--no-figure", action="store_true")
    ap.add_argument("--out", type=Path, default=ROOT / "reports" / "aircraft_multigains.png")
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    model = load_model("aircraft")
    assert model.folder is not None
    net = load_network(model.network_path, inputs=model.network_inputs)
    t = time.perf_counter()
    eps = certify_epsilon(model, net)
    t_eps = time.perf_counter() - t
    eps_f = float(Fraction(eps.epsilon))
    beta = model.u_bar / model.u_scale - eps_f
    lower, upper = model.workspace
    print(f"aircraft, network {net.n_inputs}-{'-'.join(map(str, net.hidden_sizes))}-1 ({model.network_path.name}), "
          f"workspace z1 in [{lower[0]:g}, {upper[0]:g}], v in [{lower[1]:g}, {upper[1]:g}]")
    print(f"certified epsilon {eps.epsilon} (units of u_scale = {model.u_scale:g} N; witness {eps.lower:.6g}, "
          f"ratio {eps.ratio:.4f}, {eps.leaves} boxes, {eps.status}, {t_eps:.2f} s); "
          f"tightened bound u_bar/u_scale - epsilon = {beta:.6g}")

    names = [n for n in list_gains(model.folder) if n.startswith("lmi_")]
    rows: list[dict[str, Any]] = []
    for name in names:
        gain = load_gain(model.folder, name, model.A, model.B)
        ref = lmi_gain(model.A, model.B, gain.kappa_exact)
        same = ref.P_exact == gain.P_exact and ref.K_exact == gain.K_exact
        pr = LevelProblem(network=net, lower=lower, upper=upper, A=model.A, B=model.B, K=gain.K, P=gain.P,
                          kappa=gain.kappa, epsilon=eps_f, u_bar=model.u_bar, u_scale=model.u_scale, model=model.name)
        t = time.perf_counter()
        q = level_qp(pr)
        t_qp = time.perf_counter() - t
        t = time.perf_counter()
        m = level_miqp(pr)
        t_mi = time.perf_counter() - t
        P = np.asarray(gain.P, dtype=float)
        Pinv = np.linalg.inv(P)
        rows.append({
            "name": name, "kappa": gain.kappa, "K": np.asarray(gain.K, dtype=float), "P": P, "level": q.level,
            "miqp": m.level, "rel": abs(q.level - m.level) / max(q.level, m.level), "active": _describe(dict(q.active)),
            "area": math.pi * q.level / math.sqrt(float(np.linalg.det(P))),
            "extent": [math.sqrt(q.level * Pinv[i, i]) for i in range(2)], "t_qp": t_qp, "t_mi": t_mi,
            "regions": q.stats["regions"], "same": same,
        })

    print(f"\n{'gain':>10} {'kappa':>5} {'K':>20} {'level c':>12} {'miqp rel':>8} {'area':>10} "
          f"{'|z1|max':>7} {'|z2|max':>8} {'regions':>7} {'qp s':>6} {'miqp s':>6}  active piece")
    for r in rows:
        K = "[" + ", ".join(f"{k:g}" for k in r["K"]) + "]"
        print(f"{r['name']:>10} {r['kappa']:>5g} {K:>20} {r['level']:>12.6g} {r['rel']:>8.1e} {r['area']:>10.4g} "
              f"{r['extent'][0]:>7.4f} {r['extent'][1]:>8.4f} {r['regions']:>7} {r['t_qp']:>6.3f} {r['t_mi']:>6.3f}  "
              f"{r['active']}")
    print("(level: floating-point optimum of level_qp; area = pi c / sqrt(det P); |zi|max = sqrt(c (P^-1)_ii))")
    if not all(r["same"] for r in rows):
        print("note: a preset differs from lmi_gain(A, B, kappa)")
    else:
        print("presets equal lmi_gain(model.A, model.B, kappa) exactly")
    if not args.no_figure:
        print(figure(rows, net, beta, lower, upper, args.out))
    print(f"total {time.perf_counter() - t0:.1f} s (2 shared cores: timings noisy)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
