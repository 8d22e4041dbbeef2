"""Benchmark: one full-batch training step of ``verify train`` against torch's own layers and autograd.

The data are Quad1D's training set (``verify.network.train.training_points`` on the default
workspace: the 24^3 grid and 20,000 seeded points, 33,824 rows) with phi_u/u_scale as the target,
normalised as ``train_network`` does. For each network shape two loops run the same steps from the
same seeded initialisation, one after the other in this process (single-threaded torch, as in
training):

``autograd``  the baseline: ``torch.nn.Sequential(Linear, ReLU, ..., Linear)`` in float64, the loss
              on its output, ``loss.backward()``, ``Adam.step()`` (what ``verify train`` ran before
              2026-12-20);
``written``   the toolkit's step (:func:`verify.network.train._forward`, ``_backward``): activations
              one row per neuron, the ReLU in place, its mask in one pass, the loss's gradient
              from autograd on the output vector only.

Half the steps use the mean square, half the smooth p-norm of the minimax phase (p = 32). Printed:
milliseconds per step of each (the median of ``--repeats`` timings), their ratio, and the largest
relative difference of the first step's gradients (the two must agree to rounding).

Usage::

    .venv/bin/python bench/bench_training.py [--steps 200] [--repeats 3] [--shapes 5 16 32 16x16]

Wall-clock timings on a shared machine: noisy, run both loops in the same minute. Not a test.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import torch

from verify.model import load_model
from verify.network.train import (
    _backward,
    _forward,
    retain_freed_memory,
    training_points,
)


def _layers(sizes: list[int], seed: int) -> list[torch.nn.Linear]:
    torch.manual_seed(seed)
    return [torch.nn.Linear(a, b).double() for a, b in zip(sizes[:-1], sizes[1:])]


def _loss(out: torch.Tensor, y: torch.Tensor, minimax: bool) -> torch.Tensor:
    if not minimax:
        return torch.mean((out - y) ** 2)
    e = torch.abs(out - y)
    m = e.max().detach()
    return m * torch.mean((e / m) ** 32.0) ** (1.0 / 32.0)


def run_autograd(sizes: list[int], X: torch.Tensor, y: torch.Tensor, steps: int) -> tuple[float, list[torch.Tensor]]:
    lins = _layers(sizes, 0)
    mods: list[torch.nn.Module] = []
    for k, lin in enumerate(lins):
        mods.append(lin)
        if k < len(lins) - 1:
            mods.append(torch.nn.ReLU())
    model = torch.nn.Sequential(*mods)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    first: list[torch.Tensor] = []
    t0 = time.perf_counter()
    for s in range(steps):
        opt.zero_grad()
        _loss(model(X)[:, 0], y, s >= steps // 2).backward()
        if s == 0:
            first = [q.grad.clone() for lin in lins for q in (lin.weight, lin.bias)]
        opt.step()
    return (time.perf_counter() - t0) / steps, first


def run_written(sizes: list[int], X: torch.Tensor, y: torch.Tensor, steps: int) -> tuple[float, list[torch.Tensor]]:
    lins = _layers(sizes, 0)
    XT = X.t().contiguous()
    opt = torch.optim.Adam([q for lin in lins for q in (lin.weight, lin.bias)], lr=1e-3)
    first: list[torch.Tensor] = []
    t0 = time.perf_counter()
    for s in range(steps):
        out, acts = _forward(lins, XT)
        out.requires_grad_(True)
        _loss(out, y, s >= steps // 2).backward()
        _backward(lins, acts, out.grad)
        if s == 0:
            first = [q.grad.clone() for lin in lins for q in (lin.weight, lin.bias)]
        opt.step()
    return (time.perf_counter() - t0) / steps, first


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--shapes", nargs="+", default=["5", "16", "32", "16x16"],
                    help="hidden widths, 'AxB' for two hidden layers")
    a = ap.parse_args()
    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    retain_freed_memory()  # as in training (both loops profit)
    model = load_model("quad1d")
    lo, hi = model.workspace
    Xn = training_points(lo, hi, 24, 0)
    yn = model.target(Xn)
    centre, half = (hi + lo) / 2, (hi - lo) / 2
    X = torch.tensor((Xn - centre) / half, dtype=torch.float64)
    y = torch.tensor((yn - yn.mean()) / yn.std(), dtype=torch.float64)
    print(f"Quad1D training set: {X.shape[0]} points x {X.shape[1]} inputs; {a.steps} steps per loop, "
          f"median of {a.repeats}")
    print(f"{'hidden':>8} {'autograd ms':>12} {'written ms':>11} {'speed-up':>9} {'grad rel.diff':>14}")
    for shape in a.shapes:
        hidden = [int(w) for w in shape.split("x")]
        sizes = [X.shape[1], *hidden, 1]
        ta, tw, diff = [], [], 0.0
        for _ in range(a.repeats):
            t, g_a = run_autograd(sizes, X, y, a.steps)
            ta.append(t)
            t, g_w = run_written(sizes, X, y, a.steps)
            tw.append(t)
            diff = max(float((p - q).abs().max() / max(float(p.abs().max()), 1e-300)) for p, q in zip(g_a, g_w))
        ma, mw = statistics.median(ta) * 1e3, statistics.median(tw) * 1e3
        print(f"{shape:>8} {ma:12.2f} {mw:11.2f} {ma / mw:9.2f} {diff:14.1e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
