"""Training of the ReLU approximation of phi_u / u_scale (torch, CPU, seeded, deterministic).

Two phases, because the certified error bound (the sup of the error) shrinks the admissible set:

1. mean-squared error with Adam, to find the shape;
2. a minimax phase minimising a high power mean of the absolute error,
   ``(mean |e|^p)^(1/p)`` with ``p`` raised geometrically (8 -> ``p_max``), which approaches the
   L-infinity error while keeping gradients informative, plus a last pure max-error phase on the
   worst points of the grid.

Inputs are scaled to [-1, 1] over the workspace and the target is standardised during training;
both affine maps are folded into the first and last layers before the network is returned, so the
saved weights act on raw model units (contract section 2).

Training is reproducible bit for bit at a fixed thread count: ``torch.manual_seed``,
``torch.use_deterministic_algorithms(True)`` and ``torch.set_num_threads(1)``.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from verify.errors import InputError
from verify.network.core import ReluNetwork

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TrainSettings:
    """Settings of :func:`train_network` (all recorded in the network's metadata)."""

    hidden: tuple[int, ...] = (5,)
    seed: int = 0
    grid_points: int = 24  # per input dimension, for the training grid
    mse_steps: int = 3000
    minimax_steps: int = 4000
    p_max: float = 64.0
    lr: float = 1e-2
    eval_points: int = 41  # per dimension, for the reported sampled max error (a different grid)
    restarts: int = 3  # independent initialisations; the best sampled max error is kept

    def __post_init__(self) -> None:
        if not self.hidden or any(int(h) < 1 for h in self.hidden):
            raise InputError(f"train.hidden: expected positive layer widths, found {self.hidden}")
        for name in ("grid_points", "eval_points", "restarts"):
            if int(getattr(self, name)) < 1:
                raise InputError(f"train.{name}: expected a positive integer")
        if self.mse_steps < 0 or self.minimax_steps < 0:
            raise InputError("train: step counts must be non-negative")

    def to_dict(self) -> dict[str, Any]:
        """The settings as a JSON-serialisable dict.

        Returns
        -------
        dict
            Plain lists, numbers and strings (the ``--json`` form).
        """
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


@dataclass(frozen=True)
class TrainResult:
    """A trained network with its sampled errors (lower estimates of the sup, not bounds).

    Attributes
    ----------
    network
        The trained network.
    sampled_max_error, sampled_rms_error
        Max and RMS of |phi_u/u_scale - N| on an ``eval_grid``-per-dimension grid.
    eval_grid
        Grid points per dimension of that evaluation.
    seconds
        Training time.
    history
        The loss after each logged step.
    """

    network: ReluNetwork
    sampled_max_error: float
    sampled_rms_error: float
    eval_grid: int
    seconds: float
    history: tuple[float, ...] = field(default_factory=tuple)


#: Largest tensor grid used for evaluation (and :data:`MAX_TRAIN_POINTS` for training); beyond it
#: (four inputs and more) the points are sampled uniformly instead (the box's corners included), so
#: that the cost no longer grows exponentially with the input dimension.
MAX_GRID_POINTS = 100_000
#: Largest training grid (24^3 = 13,824 points for three inputs stays a grid).
MAX_TRAIN_POINTS = 30_000
#: Uniform points added between the nodes of a training grid (none once the set is a sample).
EXTRA_RANDOM_POINTS = 20_000
#: Seed of the sampled evaluation set (fixed: the reported error is comparable across trainings).
EVAL_SEED = 20261215


def grid(lower: np.ndarray, upper: np.ndarray, n: int) -> np.ndarray:
    """Uniform tensor grid with ``n`` points per dimension (corners included)."""
    axes = [np.linspace(lo, hi, n) for lo, hi in zip(lower, upper)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(lower))


def point_set(lower: np.ndarray, upper: np.ndarray, n: int, seed: int, budget: int = MAX_GRID_POINTS) -> np.ndarray:
    """The ``n``-per-input grid of the box when it has at most ``budget`` points, else ``budget``
    uniform points (seeded) and the box's corners.

    Parameters
    ----------
    lower, upper
        The box.
    n
        Grid points per input.
    seed
        Seed of the sample (used only beyond the grid budget).
    budget
        Largest number of grid points.

    Returns
    -------
    numpy.ndarray
        The points, one per row.
    """
    d = len(lower)
    if n ** d <= budget:
        return grid(lower, upper, n)
    corners = grid(lower, upper, 2)
    return np.vstack([corners, np.random.default_rng(seed).uniform(lower, upper, size=(budget, d))])


def training_points(lower: np.ndarray, upper: np.ndarray, n: int, seed: int) -> np.ndarray:
    """The training set: the ``n``-per-input grid and up to :data:`EXTRA_RANDOM_POINTS` seeded
    uniform points between its nodes (at most four per grid point); beyond :data:`MAX_TRAIN_POINTS`
    grid points (four inputs and more) the :func:`point_set` sample alone.

    The sample is already uniform, so extra uniform points would only enlarge it: at four inputs
    they made it 50,016 points instead of 30,016 and the training 2.1 times slower (CPU time: the
    activations no longer fit the cache), for no gain in the sampled sup error (models/maglev,
    width 16, three restarts: 444 s and 0.1764 after the refit with them, 213 s and 0.1636
    without). Up to three inputs the set is unchanged (same points, same networks).

    Parameters
    ----------
    lower, upper
        The box.
    n
        Grid points per input.
    seed
        Seed of the random points.

    Returns
    -------
    numpy.ndarray
        The points, one per row.
    """
    d = len(lower)
    Xg = point_set(lower, upper, n, seed, MAX_TRAIN_POINTS)
    if n ** d > MAX_TRAIN_POINTS:
        return Xg
    rng = np.random.default_rng(seed)
    Xr = rng.uniform(lower, upper, size=(min(EXTRA_RANDOM_POINTS, 4 * len(Xg)), d))
    return np.vstack([Xg, Xr])


def train_network(
    target: Callable[[np.ndarray], np.ndarray],
    inputs: Sequence[str],
    lower: np.ndarray,
    upper: np.ndarray,
    *,
    settings: TrainSettings = TrainSettings(),
    progress: Callable[[float], None] | None = None,
    jobs: int = 1,
) -> TrainResult:
    """Train a ReLU network approximating ``target`` (numpy, rows in ``inputs`` order) on the box.

    Returns the network in raw units with metadata (settings, sampled errors, box) and the sampled
    max error on an evaluation grid distinct from the training grid. ``jobs > 1`` runs the seeded
    restarts in that many worker processes: the same networks, bit for bit, sooner.

    ``progress``, when given, is called as ``progress(fraction)`` with the fraction of the
    optimiser steps of all restarts done (every 200 steps of a restart; with ``jobs > 1`` as the
    workers' counts arrive, at most about four times a second, and as each restart ends), never
    decreasing, the last call with 1.0. It changes nothing that is trained.
    """
    import torch

    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    if lower.shape != (len(inputs),) or upper.shape != (len(inputs),):
        raise InputError(f"train: workspace must have {len(inputs)} bounds per side")
    t0 = time.perf_counter()
    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)

    X = training_points(lower, upper, settings.grid_points, settings.seed)
    y = np.asarray(target(X), dtype=float)
    if not np.all(np.isfinite(y)):
        raise InputError("train: the target is not finite on the workspace")
    centre, half = (upper + lower) / 2, (upper - lower) / 2
    half = np.where(half > 0, half, 1.0)
    y_mean, y_std = float(y.mean()), float(y.std()) or 1.0
    Xt = torch.tensor((X - centre) / half, dtype=torch.float64)
    yt = torch.tensor((y - y_mean) / y_std, dtype=torch.float64)

    best: tuple[float, ReluNetwork] | None = None
    history: list[float] = []
    job = (Xt.numpy(), yt.numpy(), len(inputs), tuple(settings.hidden), settings.seed, settings.mse_steps,
           settings.minimax_steps, settings.p_max, settings.lr)
    total = settings.restarts * (settings.mse_steps + settings.minimax_steps)
    workers = max(1, min(int(jobs), settings.restarts))
    if workers > 1:  # independent, seeded restarts: the same networks as one after the other
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        ctx = mp.get_context("spawn")
        # the workers' step counts come back on a queue (given at their start: a queue cannot travel
        # with a task); only what is reported, never what is trained, depends on it
        steps_q = ctx.Queue() if progress else None
        try:
            with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_start,
                                     initargs=(steps_q,)) as pool:
                futures = [pool.submit(_restart_in_worker, job, r) for r in range(settings.restarts)]
                if progress and steps_q is not None:
                    _follow(futures, steps_q, settings.mse_steps + settings.minimax_steps, progress)
                results = [f.result() for f in futures]
        finally:
            if steps_q is not None:
                steps_q.close()
                steps_q.cancel_join_thread()
    else:
        def step_progress(done: int, r: int) -> None:
            if progress:
                progress((r * (settings.mse_steps + settings.minimax_steps) + done) / total)

        retain_freed_memory()  # once, for the restarts run here
        results = [_restart(job, r, step_progress) for r in range(settings.restarts)]
        if progress:
            progress(1.0)
    for r, (Ws, bs) in enumerate(results):
        net = _fold_arrays(Ws, bs, inputs, centre, half, y_mean, y_std)
        err = sampled_error(net, target, lower, upper, settings.eval_points)[0]
        history.append(err)
        log.info("restart %d: sampled max error %.6g", r, err)
        if best is None or err < best[0]:
            best = (err, net)
    assert best is not None
    net = best[1]
    max_err, rms = sampled_error(net, target, lower, upper, settings.eval_points)
    meta = {
        "input_lower": lower.tolist(),
        "input_upper": upper.tolist(),
        "training": {
            "settings": settings.to_dict(),
            "sampled_max_error": max_err,
            "sampled_rms_error": rms,
            "eval_grid_per_dim": settings.eval_points,
            "note": "sampled errors are lower estimates of the sup; the certified bound is computed separately",
            "torch": torch.__version__,
        },
    }
    net = ReluNetwork(net.inputs, net.weights, net.biases, meta)
    return TrainResult(net, max_err, rms, settings.eval_points, time.perf_counter() - t0, tuple(history))


_STEPS_QUEUE: Any = None


def _worker_start(queue: Any) -> None:
    """Initializer of a training worker: the queue its step counts go to (None: no progress)."""
    global _STEPS_QUEUE
    _STEPS_QUEUE = queue
    retain_freed_memory()


def _restart_in_worker(job: tuple[Any, ...], r: int) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """:func:`_restart` in a worker process, its step counts put on the worker's queue."""
    q = _STEPS_QUEUE
    return _restart(job, r, None if q is None else (lambda done, rr: q.put((rr, done))))


def _follow(futures: list[Any], queue: Any, per_restart: int, progress: Callable[[float], None]) -> None:
    """Report the fraction of training steps done by the workers until every restart has ended."""
    import queue as queue_mod
    from concurrent.futures import FIRST_COMPLETED, wait

    steps = [0] * len(futures)
    pending = set(futures)
    last = -1.0
    while pending:
        _, pending = wait(pending, timeout=0.25, return_when=FIRST_COMPLETED)
        while True:
            try:
                r, done = queue.get_nowait()
            except (queue_mod.Empty, OSError, ValueError):
                break
            steps[r] = max(steps[r], done)
        for k, f in enumerate(futures):
            if f.done():
                steps[k] = per_restart
        frac = sum(steps) / max(1, per_restart * len(futures))
        if frac > last:
            last = frac
            progress(frac)


#: glibc ``mallopt`` parameters (malloc.h): M_TRIM_THRESHOLD, M_TOP_PAD, M_MMAP_THRESHOLD.
_M_TRIM_THRESHOLD, _M_TOP_PAD, _M_MMAP_THRESHOLD = -1, -2, -3


def retain_freed_memory() -> bool:
    """Let glibc keep the buffers a training step frees for the next step (Linux only).

    Every Adam step allocates and frees the same few megabyte-sized tensors; with glibc's defaults
    they are returned to the system (``mmap``/``munmap``, heap trimming) and the next step takes
    fresh, zero-filled pages: a third of a restart's time went to the kernel's page faults (sys
    4.5 s of 17.5 s on a 3-32-1 network, 1,000 steps), more with two training processes. Raising the
    mmap and trim thresholds keeps them in the process heap (a 3-32-1 restart: 16.5 s -> 11.1 s).
    It changes where memory comes from, never a computed value; the process keeps up to ~1 GB
    freed memory for reuse. Elsewhere than glibc it does nothing.

    Returns
    -------
    bool
        Whether the settings were applied.
    """
    import ctypes
    import ctypes.util
    import sys

    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # not glibc (e.g. musl has no mallopt)
        return False
    return bool(mallopt(_M_MMAP_THRESHOLD, 1 << 25) and mallopt(_M_TRIM_THRESHOLD, 1 << 30)
                and mallopt(_M_TOP_PAD, 1 << 28))


def _restart(job: tuple[Any, ...], r: int, progress: Callable[[int, int], None] | None) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """One seeded restart (Adam on the mean square, then on a smooth p-norm of the error) on the
    normalised data of ``job``; the trained layers as arrays. Runs in a worker process too."""
    import torch

    X, y, n_in, hidden, seed, mse_steps, minimax_steps, p_max, lr = job
    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    Xt, yt = torch.from_numpy(X), torch.from_numpy(y)
    torch.manual_seed(seed * 1000 + r)
    sizes = [n_in, *hidden, 1]
    lins = [torch.nn.Linear(a, b).double() for a, b in zip(sizes[:-1], sizes[1:])]  # torch's seeded init
    XT = Xt.t().contiguous()
    opt = torch.optim.Adam([q for lin in lins for q in (lin.weight, lin.bias)], lr=lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, max(1, mse_steps))
    done = 0
    for step in range(mse_steps):
        out, acts = _forward(lins, XT)
        out.requires_grad_(True)
        torch.mean((out - yt) ** 2).backward()
        _backward(lins, acts, out.grad)
        opt.step()
        sched.step()
        done += 1
        if progress and step % 200 == 0:
            progress(done, r)
    opt = torch.optim.Adam([q for lin in lins for q in (lin.weight, lin.bias)], lr=lr / 5)
    for step in range(minimax_steps):
        frac = step / max(1, minimax_steps - 1)
        p = 8.0 * (p_max / 8.0) ** min(1.0, 1.25 * frac)
        out, acts = _forward(lins, XT)
        out.requires_grad_(True)
        e = torch.abs(out - yt)
        m = e.max().detach()
        (m * torch.mean((e / m) ** p) ** (1.0 / p)).backward()
        _backward(lins, acts, out.grad)
        opt.step()
        done += 1
        if progress and step % 200 == 0:
            progress(done, r)
    return ([lin.weight.detach().numpy().astype(float).copy() for lin in lins],
            [lin.bias.detach().numpy().astype(float).copy() for lin in lins])


def _forward(lins: list[Any], XT: Any) -> tuple[Any, list[Any]]:
    """The network's output on the points (columns of ``XT``) and every layer's input activations.

    The full-batch step is memory-bound: activations are kept feature-major (one row per neuron,
    ``W @ A + b``) because the thin products of this shape run 1.5-2x faster than torch's
    row-major ``Linear`` and its autograd (a 3-32-1 step on 33,824 points: 17 -> 11 ms); the ReLU
    is applied in place (its mask is ``A > 0`` on the activations kept)."""
    import torch

    acts = [XT]
    A = XT
    last = len(lins) - 1
    with torch.no_grad():
        for k, lin in enumerate(lins):
            H = torch.addmm(lin.bias[:, None], lin.weight, A)
            if k < last:
                A = H.clamp_min_(0.0)
                acts.append(A)
    return H[0].detach(), acts


def _backward(lins: list[Any], acts: list[Any], g: Any) -> None:
    """Set each layer's ``.grad`` from the loss gradient ``g`` with respect to the output (the
    chain rule written out for :func:`_forward`; equal to torch's autograd to rounding, ~1e-14)."""
    import torch

    with torch.no_grad():
        G = g[None, :]
        for k in range(len(lins) - 1, -1, -1):
            A, lin = acts[k], lins[k]
            lin.weight.grad = torch.mv(A, G[0])[None, :] if G.shape[0] == 1 else G @ A.t()
            lin.bias.grad = G.sum(1)
            if k > 0:
                G = torch.outer(lin.weight[0], G[0]) if G.shape[0] == 1 else lin.weight.t() @ G
                G = torch.ops.aten.threshold_backward(G, A, 0.0)  # G where A > 0, else 0 (one pass)


def _fold_arrays(Ws: list[np.ndarray], bs: list[np.ndarray], inputs: Sequence[str], centre: np.ndarray, half: np.ndarray,
                 y_mean: float, y_std: float) -> ReluNetwork:
    """Fold the input scaling x_n = (x - centre)/half and output y = y_mean + y_std * out."""
    Ws, bs = [w.copy() for w in Ws], [b.copy() for b in bs]
    W0 = Ws[0] / half[None, :]
    b0 = bs[0] - W0 @ centre
    Ws[0], bs[0] = W0, b0
    Ws[-1] = Ws[-1] * y_std
    bs[-1] = bs[-1] * y_std + y_mean
    return ReluNetwork(tuple(inputs), tuple(Ws), tuple(bs))


def sampled_error(net: ReluNetwork, target: Callable[[np.ndarray], np.ndarray], lower: np.ndarray, upper: np.ndarray, n: int) -> tuple[float, float]:
    """Max and RMS of ``|N - target|`` on :func:`point_set` (the ``n``-per-input grid of the box, or
    a fixed sample of it beyond :data:`MAX_GRID_POINTS` points)."""
    X = point_set(lower, upper, n, EVAL_SEED)
    e = net.forward(X) - np.asarray(target(X), dtype=float)
    return float(np.max(np.abs(e))), float(np.sqrt(np.mean(e**2)))
