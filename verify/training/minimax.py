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

A sample misses the worst points more and more as the input dimension grows (100,000 points in
four dimensions are 18 per axis). When a ``worst_point`` search is given (``verify train`` passes
the second pass's error search, :func:`verify.epsilon.search.search_error_counterexample`, asked
for a point above the current sup), *search rounds* follow the sampled ones: the point found and a
local ascent from it join both the LP set and the validation set, every candidate is re-ranked on
the enlarged validation set, and the LP is solved again, until the search finds no point above
the sup (or ``search_rounds`` rounds); ``sup_before`` is then the original layer's sup on the
same enlarged set, so the refit still never reports more than it started from. Deterministic for
a given ``seed`` and a deterministic search (``verify train``'s has a box budget).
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
from verify.numeric.defaults import REFIT_SEARCH_ROUNDS
from verify.numeric.tolerances import LP_FEASIBILITY_TOL, REFIT_LP_RETRY_TOL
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
        Sampled max error of the original and of the returned output layer on the final
        validation set (enlarged by search rounds, if any).
    rounds
        Exchange rounds run (LP solves).
    points
        Size of the final LP point set.
    seconds
        Wall-clock time.
    history
        The validation sup after each LP (sampled rounds, then search rounds; the validation set
        grows in search rounds, so a later figure may be larger).
    search_rounds
        Search rounds run (calls of ``worst_point``).
    search_points
        Points the search found above the sup of its round (each added with its local ascent).
    """

    network: ReluNetwork
    sup_before: float
    sup_after: float
    rounds: int
    points: int
    seconds: float
    history: tuple[float, ...] = ()
    search_rounds: int = 0
    search_points: int = 0

    def to_dict(self) -> dict[str, Any]:
        """The figures (not the network) as a JSON-ready dict."""
        return {"sup_before": self.sup_before, "sup_after": self.sup_after, "rounds": self.rounds,
                "points": self.points, "seconds": self.seconds, "history": list(self.history),
                "search_rounds": self.search_rounds, "search_points": self.search_points}


def _hidden(net: ReluNetwork, X: np.ndarray) -> np.ndarray:
    """Last hidden layer's activations at the rows of X (N x h)."""
    h = X
    for W, b in zip(net.weights[:-1], net.biases[:-1]):
        h = np.maximum(h @ np.asarray(W, dtype=float).T + np.asarray(b, dtype=float), 0.0)
    return h


def _fit(H: np.ndarray, y: np.ndarray, tols: tuple[float, ...] = (LP_FEASIBILITY_TOL, REFIT_LP_RETRY_TOL)) -> tuple[np.ndarray, float] | None:
    """The Chebyshev fit ``[w; c]`` of y by ``H w + c`` on the rows, or None if the LP fails at
    every feasibility tolerance of ``tols`` (tried in turn)."""
    n, h = H.shape
    A1 = np.hstack([H, np.ones((n, 1))])
    # variables (w, c, t): A1 v - t <= y and -A1 v - t <= -y
    A = np.vstack([np.hstack([A1, -np.ones((n, 1))]), np.hstack([-A1, -np.ones((n, 1))])])
    cost = np.zeros(h + 2)
    cost[-1] = 1.0
    for tol in tols:
        res = solve_lp(cost, A, np.full(2 * n, -np.inf), np.concatenate([y, -y]),
                       np.concatenate([np.full(h + 1, -np.inf), [0.0]]), np.full(h + 2, np.inf), feas_tol=tol)
        if res.status == "optimal" and res.x is not None:
            return res.x[: h + 1], float(res.x[-1])
        logger.debug("refit LP: HiGHS ended %s at feasibility tolerance %g", res.message, tol)
    return None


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
    worst_point: Callable[[ReluNetwork, float], np.ndarray | None] | None = None,
    search_rounds: int = REFIT_SEARCH_ROUNDS,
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
    worst_point
        ``worst_point(network, sup)``: a point (one row, the network's input order) where the
        network's error exceeds ``sup``, or None when none was found. Called with the best
        network so far and its validation sup after the sampled rounds (see the module docstring).
    search_rounds
        Largest number of search rounds with ``worst_point`` (default
        :data:`verify.numeric.defaults.REFIT_SEARCH_ROUNDS`: none).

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
    candidates = [(W_out[0], float(b_out[0]))]  # every output layer tried, the original first
    best = (sup0, 0)  # (validation sup, index into candidates)
    history: list[float] = []
    n_rounds = 0

    def err_of(w: np.ndarray, c: float) -> Callable[[np.ndarray], np.ndarray]:
        return lambda Z: _hidden(net, Z) @ w + c - np.asarray(target(Z), dtype=float)

    def solve() -> tuple[np.ndarray, float, np.ndarray] | None:
        """One LP on X; its candidate ranked on V (``best`` updated). None if the LP failed."""
        nonlocal best
        sol = _fit(_hidden(net, X), yX)
        if sol is None:
            logger.debug("refit: the LP failed; keeping the best candidate so far")
            return None
        v, t = sol
        w, c = v[:-1], float(v[-1])
        candidates.append((w, c))
        eV = HV @ w + c - yV
        sup = float(np.max(np.abs(eV)))
        history.append(sup)
        logger.debug("refit LP %d: sup %.6g on %d points, validation sup %.6g", len(history), t, X.shape[0], sup)
        if sup < best[0]:
            best = (sup, len(candidates) - 1)
        return w, c, eV

    for _ in range(rounds):
        before = best[0]
        found = solve()
        n_rounds += 1
        if progress is not None:
            progress(n_rounds, rounds)
        if found is None or not best[0] < before * (1 - rel_tol):
            break
        w, c, eV = found
        worst = V[np.argsort(-np.abs(eV))[:add_per_round]]
        new = np.vstack([worst, _ascend(err_of(w, c), worst, lower, upper, rng)])
        X = np.vstack([X, new])
        yX = np.concatenate([yX, np.asarray(target(new), dtype=float)])
    n_search = n_found = 0
    while worst_point is not None and n_search < search_rounds:
        w, c = candidates[best[1]]
        point = worst_point(_with_output(net, w, c), best[0])
        n_search += 1
        if point is None:
            break
        n_found += 1
        start = np.clip(np.asarray(point, dtype=float).reshape(1, d), lower, upper)
        new = np.vstack([start, _ascend(err_of(w, c), start, lower, upper, rng)])
        y_new = np.asarray(target(new), dtype=float)
        if not np.all(np.isfinite(y_new)):  # outside phi_u's domain: the sampled refit stands
            logger.info("refit: the target is not finite at a point the search found; search rounds end")
            break
        V, yV, HV = np.vstack([V, new]), np.concatenate([yV, y_new]), np.vstack([HV, _hidden(net, new)])
        sups = [float(np.max(np.abs(HV @ cw + cc - yV))) for cw, cc in candidates]  # re-ranked on the larger V
        best = (min(sups), int(np.argmin(sups)))
        logger.debug("refit search round %d: a point above the sup; the best candidate's sup on %d validation "
                     "points is %.6g", n_search, V.shape[0], best[0])
        X, yX = np.vstack([X, new]), np.concatenate([yX, y_new])
        if solve() is None:
            break
    if progress is not None:
        progress(n_rounds, n_rounds)
    if n_found:  # the original layer's sup on the same (enlarged) validation set as sup_after
        sup0 = float(np.max(np.abs(HV @ W_out[0] + b_out[0] - yV)))
    w_best, c_best = candidates[best[1]]
    out = net if best[1] == 0 else _with_output(net, w_best, c_best)
    return RefitResult(out, sup0, best[0], n_rounds, int(X.shape[0]), time.perf_counter() - t0, tuple(history),
                       n_search, n_found)


def _with_output(net: ReluNetwork, w: np.ndarray, c: float) -> ReluNetwork:
    """``net`` with the output layer ``w' h + c``."""
    return net.with_layers([*net.weights[:-1], np.asarray(w, dtype=float)[None, :]], [*net.biases[:-1], np.array([c])])
