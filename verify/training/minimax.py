r"""The Chebyshev refit of a network's output layer, with an exchange loop.

With the hidden layers fixed, the network is linear in its output layer: :math:`N(x) = w^\top
h(x) + c` with :math:`h` the last hidden layer's activations. On a finite point set :math:`X` the
minimax fit

.. math::
    \min_{w, c, t} \; t \quad \text{s.t.} \quad -t \le w^\top h(x) + c - y(x) \le t \quad (x \in X)

is a linear program (:func:`verify.solvers.lp.solve_lp`). The sup over the workspace is larger
than over :math:`X`, so an *exchange loop* adds the worst points of a validation set and of a
local ascent from them, and solves again, until the validation sup stops improving by more than
``rel_tol``. Of all candidates (the original output layer included) the one with the least
validation sup is kept, so a refit never reports a larger sampled error than it started from.
Deterministic for a given ``seed``.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from verify.errors import InputError
from verify.network.core import ReluNetwork
from verify.solvers.lp import solve_lp

logger = logging.getLogger(__name__)

__all__ = ["RefitResult", "chebyshev_refit"]


@dataclass(frozen=True)
class RefitResult:
    """The outcome of :func:`chebyshev_refit`.

    Attributes
    ----------
    network
        The network with the refitted output layer (the input network when no candidate was
        better).
    sup_before, sup_after
        Sampled max error on the validation set before and after.
    rounds
        Exchange rounds run (LP solves).
    points
        Size of the final LP point set.
    seconds
        Wall-clock time.
    history
        The validation sup after each round.
    """

    network: ReluNetwork
    sup_before: float
    sup_after: float
    rounds: int
    points: int
    seconds: float
    history: tuple[float, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """The figures (not the network) as a JSON-ready dict."""
        return {"sup_before": self.sup_before, "sup_after": self.sup_after, "rounds": self.rounds,
                "points": self.points, "seconds": self.seconds, "history": list(self.history)}


def _hidden(net: ReluNetwork, X: np.ndarray) -> np.ndarray:
    """Last hidden layer's activations at the rows of X (N x h)."""
    h = X
    for W, b in zip(net.weights[:-1], net.biases[:-1]):
        h = np.maximum(h @ np.asarray(W, dtype=float).T + np.asarray(b, dtype=float), 0.0)
    return h


def _fit(H: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, float] | None:
    """The Chebyshev fit ``[w; c]`` of y by ``H w + c`` on the rows, or None if the LP fails."""
    n, h = H.shape
    A1 = np.hstack([H, np.ones((n, 1))])
    # variables (w, c, t): A1 v - t <= y and -A1 v - t <= -y
    A = np.vstack([np.hstack([A1, -np.ones((n, 1))]), np.hstack([-A1, -np.ones((n, 1))])])
    cost = np.zeros(h + 2)
    cost[-1] = 1.0
    res = solve_lp(cost, A, np.full(2 * n, -np.inf), np.concatenate([y, -y]),
                   np.concatenate([np.full(h + 1, -np.inf), [0.0]]), np.full(h + 2, np.inf))
    if res.status != "optimal" or res.x is None:
        return None
    return res.x[: h + 1], float(res.x[-1])


def _ascend(err: Callable[[np.ndarray], np.ndarray], X0: np.ndarray, lower: np.ndarray, upper: np.ndarray,
            rng: np.random.Generator, steps: int = 12, tries: int = 24) -> np.ndarray:
    """Local ascent of ``|err|`` from the rows of X0: random perturbations in neighbourhoods that
    shrink by half each step, a move kept when it raises the error (vectorised over the rows)."""
    X = X0.copy()
    best = np.abs(err(X))
    scale = (upper - lower) / 16
    for _ in range(steps):
        cand = X[:, None, :] + rng.uniform(-1, 1, size=(X.shape[0], tries, X.shape[1])) * scale
        cand = np.clip(cand, lower, upper).reshape(-1, X.shape[1])
        e = np.abs(err(cand)).reshape(X.shape[0], tries)
        k = np.argmax(e, axis=1)
        gain = e[np.arange(X.shape[0]), k] > best
        X[gain] = cand.reshape(X.shape[0], tries, -1)[np.arange(X.shape[0]), k][gain]
        best = np.maximum(best, e[np.arange(X.shape[0]), k])
        scale = scale / 2
    return X


def chebyshev_refit(
    net: ReluNetwork,
    target: Callable[[np.ndarray], np.ndarray],
    lower: np.ndarray,
    upper: np.ndarray,
    *,
    validation: np.ndarray | None = None,
    samples: int = 6000,
    rounds: int = 8,
    add_per_round: int = 256,
    rel_tol: float = 1e-3,
    seed: int = 0,
    progress: Callable[[int, int], None] | None = None,
) -> RefitResult:
    """Refit the output layer of ``net`` for the least sampled max error (see the module docstring).

    Parameters
    ----------
    net
        The trained network (inputs in the order of the rows given to ``target``).
    target
        The function approximated (``phi_u/u_scale`` at rows, floats).
    lower, upper
        The box (the workspace).
    validation
        The validation points (rows); default: 100,000 uniform points of the box and its corners.
    samples
        Uniform points of the first LP point set (the box's corners are added).
    rounds
        Largest number of exchange rounds.
    add_per_round
        Worst validation points added per round (each also ascended locally).
    rel_tol
        Stop when a round improves the validation sup by less than this fraction.
    seed
        Seed of every random draw.
    progress
        Called as ``progress(done, rounds)`` after each exchange round (``done`` rounds so far),
        and a last time as ``progress(n, n)`` when the refit ends after ``n`` rounds (``n <=
        rounds``: it stops early once a round no longer improves). Changes nothing computed.

    Returns
    -------
    RefitResult
        The best network found and its figures.

    Raises
    ------
    InputError
        A box that does not match the network's inputs, or a target that is not finite.
    """
    t0 = time.perf_counter()
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    d = net.n_inputs
    if lower.shape != (d,) or upper.shape != (d,) or not np.all(lower < upper):
        raise InputError(f"refit: expected {d} lower bounds below {d} upper bounds")
    rng = np.random.default_rng(seed)
    corners = np.array(np.meshgrid(*[[a, b] for a, b in zip(lower, upper)], indexing="ij")).reshape(d, -1).T
    V = np.vstack([rng.uniform(lower, upper, size=(100_000, d)), corners]) if validation is None else np.asarray(validation, dtype=float)
    yV = np.asarray(target(V), dtype=float)
    X = np.vstack([rng.uniform(lower, upper, size=(samples, d)), corners])
    yX = np.asarray(target(X), dtype=float)
    if not (np.all(np.isfinite(yV)) and np.all(np.isfinite(yX))):
        raise InputError("refit: the target is not finite on the box")
    HV = _hidden(net, V)
    W_out = np.asarray(net.weights[-1], dtype=float)
    b_out = np.asarray(net.biases[-1], dtype=float)
    sup0 = float(np.max(np.abs(HV @ W_out[0] + b_out[0] - yV)))
    best = (sup0, W_out, b_out)
    history: list[float] = []
    n_rounds = 0
    for _ in range(rounds):
        sol = _fit(_hidden(net, X), yX)
        n_rounds += 1
        if progress is not None:
            progress(n_rounds, rounds)
        if sol is None:
            logger.debug("refit: the LP failed; keeping the best candidate so far")
            break
        v, t = sol
        w, c = v[:-1], float(v[-1])
        eV = HV @ w + c - yV
        sup = float(np.max(np.abs(eV)))
        history.append(sup)
        logger.debug("refit round %d: LP sup %.6g on %d points, validation sup %.6g", n_rounds, t, X.shape[0], sup)
        improved = sup < best[0] * (1 - rel_tol)
        if sup < best[0]:
            best = (sup, w[None, :], np.array([c]))
        if not improved:
            break
        worst = V[np.argsort(-np.abs(eV))[:add_per_round]]

        def err(Z: np.ndarray, w: np.ndarray = w, c: float = c) -> np.ndarray:
            return _hidden(net, Z) @ w + c - np.asarray(target(Z), dtype=float)

        new = np.vstack([worst, _ascend(err, worst, lower, upper, rng)])
        X = np.vstack([X, new])
        yX = np.concatenate([yX, np.asarray(target(new), dtype=float)])
    if progress is not None:
        progress(n_rounds, n_rounds)
    sup_best, W_best, b_best = best
    out = net if W_best is W_out else net.with_layers([*net.weights[:-1], W_best], [*net.biases[:-1], b_best])
    return RefitResult(out, sup0, sup_best, n_rounds, int(X.shape[0]), time.perf_counter() - t0, tuple(history))
