"""The headline tightness figure for Quad1D with the paper's P (gain ``paper_clf``).

How close is the certified level to the largest level the exact input constraint allows?

``limit``
    the exact-constraint limit, estimated by ray casting on phi_u (:func:`verify.direct.ray_cast_limit`):
    an *upper* estimate of the largest c with |phi_u(z, Kz)| <= u_bar on E(P, c).
``paper``
    the paper's level 0.4329 (set by its smaller workspace face |z2| <= 1.5).
``ours (network)``
    the certified level of the pipeline (:func:`verify.certify.pipeline.certify_model`; the certificate's
    ``level``, i.e. after the back-off), with its timings.
``ours (direct)``
    the rigorous direct baseline on phi_u, no network (:func:`verify.direct.direct_level`,
    ``rel_tol = 1e-3``): what the exact constraint itself certifies.

Then what limits the network-based level: the certified epsilon, the level of the same network
with epsilon = 0, the level of the same network (same epsilon) on a workspace grown by ``--grow``
(the workspace binds only if that raises the level), the active piece, and at the level's witness
z* the exact constraint |phi_u(z*, Kz*)| against u_bar (what the network's shape costs).

Usage::

    .venv/bin/python bench/tightness.py [--grow 1.5] [--rel-tol 1e-3]

Timings are wall-clock on a shared machine: noisy. Not a test.
"""

from __future__ import annotations

import argparse
import sys
import time
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from verify.direct import direct_level, ray_cast_limit
from verify.gains import load_gain
from verify.level import LevelProblem, LevelResult, level_qp
from verify.model import load_model
from verify.network import load_network
from verify.certify.pipeline import certify_model

PAPER_LEVEL = 0.4329
GAIN = "paper_clf"


def _describe(active: dict[str, Any]) -> str:
    if active.get("kind") == "network":
        return f"network bound (sign {active['sign']:+d})"
    return f"workspace face {active.get('input')} {active.get('side')} = {active.get('value')}"


def _phi_at(model: Any, K: np.ndarray, z: np.ndarray) -> float:
    """|phi_u(z, Kz)| (floats) at a point z, through the model's target on the network inputs."""
    x = []
    for name in model.network_inputs:
        x.append(float(K @ z) if name == "v" else float(z[int(name[1:]) - 1]))
    return abs(float(model.target(np.array([x])).ravel()[0]) * model.u_scale)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--grow", type=float, default=1.5, help="factor of the larger workspace")
    ap.add_argument("--rel-tol", type=float, default=1e-3, help="rel_tol of direct_level")
    args = ap.parse_args(argv)

    t_all = time.perf_counter()
    model = load_model("quad1d")
    assert model.folder is not None
    gain = load_gain(model.folder, GAIN, model.A, model.B)
    net = load_network(model.network_path, inputs=model.network_inputs)

    t = time.perf_counter()
    ray = ray_cast_limit(model, gain)
    t_ray = time.perf_counter() - t
    t = time.perf_counter()
    out = certify_model("quad1d", gain_name=GAIN)
    t_cert = time.perf_counter() - t
    cert = out.certificate
    level_net = float(Fraction(cert["level"]))
    t = time.perf_counter()
    direct = direct_level(model, gain, rel_tol=args.rel_tol, ray=ray)
    t_direct = time.perf_counter() - t

    eps = float(Fraction(cert["epsilon"]))
    lower, upper = model.workspace

    def level(epsilon: float, lo: np.ndarray, hi: np.ndarray) -> tuple[LevelResult, float]:
        pr = LevelProblem(network=net, lower=lo, upper=hi, A=model.A, B=model.B, K=gain.K, P=gain.P,
                          kappa=gain.kappa, epsilon=epsilon, u_bar=model.u_bar, u_scale=model.u_scale)
        t0 = time.perf_counter()
        res = level_qp(pr)
        return res, time.perf_counter() - t0

    at_eps, t_at = level(eps, lower, upper)
    at_zero, t_zero = level(0.0, lower, upper)
    grown, t_grown = level(eps, lower * args.grow, upper * args.grow)
    grown0, t_grown0 = level(0.0, lower * args.grow, upper * args.grow)

    lim = ray.limit
    print(f"Quad1D, gain {GAIN} (paper P, K = {[float(k) for k in gain.K]}), network "
          f"{net.n_inputs}-{'-'.join(map(str, net.hidden_sizes))}-1 ({model.network_path.name}), u_bar {model.u_bar:g}")
    print(f"workspace |z2|<={upper[0]:g} |z3|<={upper[1]:g} |v|<={upper[2]:g}; certificate status {out.status.value}")
    print(f"\nexact-constraint limit (ray cast, upper estimate): {lim:.6f}  ({ray.directions} directions, "
          f"{t_ray:.2f} s)")
    print(f"\n{'':<16} {'level':>10} {'level/limit':>11} {'seconds':>8}  note")
    print(f"{'paper':<16} {PAPER_LEVEL:>10.4f} {PAPER_LEVEL / lim:>11.4f} {'':>8}  its face |z2| <= 1.5")
    print(f"{'ours (network)':<16} {level_net:>10.6f} {level_net / lim:>11.4f} {t_cert:>8.2f}  certified "
          f"(kernel-checked certificate, after back-off)")
    print(f"{'ours (direct)':<16} {direct.certified_level:>10.6f} {direct.ratio:>11.4f} {t_direct:>8.2f}  "
          f"rigorous on phi_u, refuted above {direct.refuted_level:.6f} (gap {direct.rel_gap:.1e}, "
          f"{direct.boxes} boxes; ray cast excluded)")
    tm = out.timings
    print("\npipeline timings (s): " + ", ".join(f"{k} {v:.2f}" for k, v in tm.items()) + f"; total {t_cert:.2f}")

    print("\nwhat limits ours (network level by level_qp, before the back-off):")
    print(f"  certified epsilon {cert['epsilon']} (tightened bound u_bar - epsilon = {model.u_bar - eps:.6f})")
    rows = [
        ("epsilon, workspace", at_eps, t_at),
        ("epsilon = 0, workspace", at_zero, t_zero),
        (f"epsilon, workspace x{args.grow:g}", grown, t_grown),
        (f"epsilon = 0, workspace x{args.grow:g}", grown0, t_grown0),
    ]
    print(f"  {'case':<30} {'level':>10} {'level/limit':>11} {'regions':>7} {'seconds':>7}  active piece")
    for name, r, tt in rows:
        print(f"  {name:<30} {r.level:>10.6f} {r.level / lim:>11.4f} {r.stats['regions']:>7} {tt:>7.2f}  "
              f"{_describe(dict(r.active))}")
    z = np.asarray(at_eps.witness)
    print(f"  witness z* of the level: {np.round(z, 5).tolist()}, |N(z*)| = {abs(at_eps.witness_output):.6f}, "
          f"exact |phi_u(z*, Kz*)| = {_phi_at(model, np.asarray(gain.K), z):.6f} (u_bar {model.u_bar:g})")
    z0 = np.asarray(at_zero.witness)
    print(f"  witness at epsilon = 0: |N| = {abs(at_zero.witness_output):.6f}, "
          f"exact |phi_u| = {_phi_at(model, np.asarray(gain.K), z0):.6f}")
    print(f"\nshares of the gap to the limit: epsilon costs {(at_zero.level - at_eps.level) / lim:.4f} of the limit, "
          f"the network's shape (epsilon = 0 vs limit) {(lim - at_zero.level) / lim:.4f}, "
          f"the back-off {(at_eps.level - level_net) / lim:.1e}")
    print(f"total {time.perf_counter() - t_all:.1f} s (2 shared cores: timings noisy)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
