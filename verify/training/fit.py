"""One network trained for the sup norm: the torch training of :mod:`verify.network.train`, then
the minimax refit of :mod:`verify.training.minimax`, with the figures ``verify train`` and
``verify sweep`` report."""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from verify.errors import DomainError, InputError, SolverError, first_line
from verify.network.core import ReluNetwork
from verify.network.train import TrainSettings, sampled_error, train_network
from verify.numeric.defaults import (  # re-exported: the one definition
    REFIT_SEARCH_BUDGET,
    REFIT_SEARCH_ROUNDS,
    REFIT_SEARCH_SECONDS,
)
from verify.training.minimax import chebyshev_refit

if TYPE_CHECKING:  # pragma: no cover
    from verify.model.model import FlatModel

__all__ = ["REFIT_SEARCH_BUDGET", "REFIT_SEARCH_ROUNDS", "REFIT_SEARCH_SECONDS", "TrainedNetwork", "search_above", "train_for_sup"]

logger = logging.getLogger(__name__)



def search_above(model: FlatModel, boxes: int = REFIT_SEARCH_BUDGET, seed: int = 0,
                 seconds: float = REFIT_SEARCH_SECONDS) -> Callable[[ReluNetwork, float], np.ndarray | None]:
    """A ``worst_point`` for :func:`~verify.training.minimax.chebyshev_refit`: the error search of
    the second pass (:func:`~verify.epsilon.search.search_error_counterexample`) asked whether the
    network's error exceeds ``sup`` anywhere on the workspace.

    Parameters
    ----------
    model : FlatModel
        The model (single-input view) whose ``phi_u/u_scale`` the network approximates.
    boxes : int
        Box budget of one search (the search is deterministic within it).
    seed : int
        Seed of the search's sampling.
    seconds : float
        Time limit of one search (a guard; reaching it makes the outcome depend on the machine).

    Returns
    -------
    callable
        ``find(network, sup)``: the re-evaluated point (network-input order) where the error
        exceeds ``sup``, or None when the search proved there is none, used its budget, or could
        not run (a model or solver failure is logged: the sampled refit stands).
    """
    from verify.epsilon.search import search_error_counterexample

    def find(net: ReluNetwork, sup: float) -> np.ndarray | None:
        try:
            res = search_error_counterexample(model, net, repr(float(sup)), time_limit=seconds, max_boxes=boxes,
                                              seed=seed)
        except (InputError, DomainError, SolverError) as exc:  # the search cannot run here: the sampled refit stands
            logger.info("refit: no error search (%s)", first_line(exc))
            return None
        logger.debug("refit search: %s", res.reason)
        if res.status == "refuted" and res.point is not None:
            return np.asarray(res.point, dtype=float)
        return None

    return find


@dataclass(frozen=True)
class TrainedNetwork:
    """A network trained by :func:`train_for_sup` and its figures (sampled errors are lower
    estimates of the sup, not bounds).

    Attributes
    ----------
    network
        The network, with the training recorded in its metadata.
    hidden
        Its hidden widths.
    sampled_max_error, sampled_rms_error
        On the evaluation point set, after the refit.
    sampled_max_error_before_refit
        The same before it.
    eval_grid_per_dim
        Points per input of the evaluation grid (sampled beyond its budget).
    seconds
        Training and refit time.
    minimax_refit
        The refit's figures (:meth:`~verify.training.minimax.RefitResult.to_dict`), or None.
    """

    network: ReluNetwork
    hidden: tuple[int, ...]
    sampled_max_error: float
    sampled_rms_error: float
    sampled_max_error_before_refit: float
    eval_grid_per_dim: int
    seconds: float
    minimax_refit: dict[str, Any] | None

    def summary(self) -> dict[str, Any]:
        """The figures (not the network) as a JSON-ready dict."""
        return {"hidden": list(self.hidden), "sampled_max_error": self.sampled_max_error,
                "sampled_rms_error": self.sampled_rms_error,
                "sampled_max_error_before_refit": self.sampled_max_error_before_refit,
                "eval_grid_per_dim": self.eval_grid_per_dim, "seconds": self.seconds,
                "minimax_refit": self.minimax_refit}


def train_for_sup(model: FlatModel, hidden: tuple[int, ...], *, seed: int = 0, mse_steps: int = 3000,
                  minimax_steps: int = 4000, restarts: int = 3, refit: bool = True,
                  progress: Callable[[float], None] | None = None, jobs: int = 1,
                  refit_progress: Callable[[int, int], None] | None = None,
                  search_rounds: int = REFIT_SEARCH_ROUNDS, search_boxes: int = REFIT_SEARCH_BUDGET) -> TrainedNetwork:
    """Train the model's ``phi_u/u_scale`` on its workspace, then refit the output layer.

    Parameters
    ----------
    model
        The flat model (its target, workspace, name and configuration).
    hidden
        Hidden layer widths.
    seed, mse_steps, minimax_steps, restarts
        As in :class:`~verify.network.train.TrainSettings`; ``seed`` also seeds the refit.
    refit
        Run the minimax refit (:func:`~verify.training.minimax.chebyshev_refit`).
    progress
        Called as ``progress(fraction)`` with the fraction of the torch training done (see
        :func:`~verify.network.train.train_network`; the last call is 1.0).
    jobs
        Worker processes for the restarts (the same network whatever the number).
    refit_progress
        Called as ``progress(done, rounds)`` by the refit (see
        :func:`~verify.training.minimax.chebyshev_refit`; the last call is ``(n, n)``).
    search_rounds, search_boxes
        The refit's search rounds (0: none) and the box budget of each: the second pass's error
        search (:func:`~verify.epsilon.search.search_error_counterexample`, sampled points with a
        local ascent, then the MILP on boxes) asked for a point above the refit's sampled sup
        (see :mod:`verify.training.minimax`).

    Returns
    -------
    TrainedNetwork
        The network (metadata: training settings, sampled errors, the refit, model, config).
    """
    settings = TrainSettings(hidden=tuple(hidden), seed=seed, mse_steps=mse_steps,
                             minimax_steps=minimax_steps, restarts=restarts)
    lo, hi = model.workspace
    res = train_network(model.target, model.network_inputs, lo, hi, settings=settings, progress=progress, jobs=jobs)
    net, max_err, rms = res.network, res.sampled_max_error, res.sampled_rms_error
    meta = dict(net.metadata)
    figures = None
    seconds = res.seconds
    if refit:
        rf = chebyshev_refit(net, model.target, lo, hi, seed=seed, progress=refit_progress,
                             worst_point=search_above(model, search_boxes, seed) if search_rounds else None,
                             search_rounds=search_rounds)
        net, seconds = rf.network, seconds + rf.seconds
        max_err, rms = sampled_error(net, model.target, lo, hi, res.eval_grid)
        figures = rf.to_dict()
        meta["training"] = dict(meta.get("training", {}), sampled_max_error=max_err, sampled_rms_error=rms,
                                minimax_refit={k: v for k, v in figures.items() if k != "seconds"},
                                sampled_max_error_before_refit=res.sampled_max_error)
    meta["model"] = model.name
    meta["config"] = model.config
    return TrainedNetwork(ReluNetwork(net.inputs, net.weights, net.biases, meta), tuple(hidden), max_err, rms,
                          res.sampled_max_error, res.eval_grid, seconds, figures)
