"""The leaves of a certificate's trees checked by worker processes (``verify check --jobs N``).

Standard library and python-flint only, like the rest of the kernel. The kernel walks each tree in
pre-order itself (the walk checks the tree's shape and yields its leaves, each with what its rule
needs: a box, a node, a path); this module cuts the leaves into contiguous slices of about
:data:`SLICE_SECONDS` of estimated work (:class:`Tree` carries an estimate per leaf) and has a
:class:`concurrent.futures.ProcessPoolExecutor` check them with the kernel's own leaf rule (the
owner's :meth:`leaf_rule`, built once per tree in each worker). Which leaves fail, and where the
walk fails, are put back in pre-order by :meth:`Pool.result`: the first failing leaf of the first
tree that fails is the one the sequential check reports, and its failure is raised unchanged, so
the verdict and its message do not depend on the number of workers.

Workers start by ``fork`` on Linux when this process runs a single thread (they then inherit the
trees: nothing is copied), else by ``spawn``: the owners (slim copies holding what the rules read,
see :meth:`Tree.__init__`) are pickled once per worker and unpickled at the kernel's precision, and
each slice carries its leaves (exact numbers, JSON-like nodes).
"""

from __future__ import annotations

import gc
import multiprocessing
import pickle
import sys
import threading
from collections.abc import Iterator
from concurrent.futures import BrokenExecutor, Future, ProcessPoolExecutor
from contextlib import contextmanager
from typing import Any, Callable

from flint import ctx

#: The workers' start method: ``None`` chooses ``"fork"`` on Linux in a single-threaded process
#: (the trees are inherited, not copied) and ``"spawn"`` otherwise; tests may force either.
START_METHOD: str | None = None
#: Estimated work (seconds) of one slice: the total over ``jobs * SLICES_PER_WORKER``, kept within
#: :data:`SLICE_SECONDS` .. :data:`SLICE_MAX_SECONDS` (but no more than 64 slices per worker).
SLICE_SECONDS = 0.05
SLICE_MAX_SECONDS = 0.25
SLICES_PER_WORKER = 8
#: Below this estimate (seconds of leaf work in all trees together) no pool is started.
PARALLEL_SECONDS = 0.3
#: ... nor below this many leaves.
PARALLEL_LEAVES = 256


class Unavailable(Exception):
    """The worker processes could not be started or died (the caller checks in process instead)."""


class Tree:
    """One tree's leaves in pre-order and the rule that checks them.

    ``owner`` has a method ``leaf_rule(kind)`` returning a function that checks one leaf (raising
    on failure); ``leaves`` are that function's arguments, ``costs`` the estimated seconds of
    each; ``error`` is the exception the walk of the tree ended with (None when the tree's shape
    holds), raised once every leaf before it holds."""

    def __init__(self, owner: Any, kind: str, leaves: list[Any], costs: list[float], error: BaseException | None) -> None:
        self.owner, self.kind, self.leaves, self.costs, self.error = owner, kind, leaves, costs, error

    def __getstate__(self) -> dict[str, Any]:
        # shipped to a spawned worker without its leaves (each slice carries its own)
        return {"owner": self.owner, "kind": self.kind}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.owner, self.kind = state["owner"], state["kind"]
        self.leaves, self.costs, self.error = [], [], None


@contextmanager
def collector_paused() -> Iterator[None]:
    """Pause Python's cyclic garbage collector (for work that creates no reference cycles but many
    long-lived objects, which would trigger full collections over the whole certificate)."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def worth_a_pool(costs: float, leaves: int) -> bool:
    """Whether leaves of this estimated total work (seconds) and number are worth worker processes."""
    return costs >= PARALLEL_SECONDS and leaves >= PARALLEL_LEAVES


# ---------------------------------------------------------------- in a worker process --------
_TREES: list[Tree] = []
_RULES: dict[int, Callable[[Any], None]] = {}


def _start(trees: list[Tree] | None, blob: bytes | None, prec: int) -> None:
    """Worker initializer: the kernel's precision, then the trees (inherited, or unpickled here)."""
    global _TREES
    ctx.prec = prec
    _TREES = trees if trees is not None else pickle.loads(blob)  # type: ignore[arg-type]
    _RULES.clear()


def _check(i: int, start: int, stop: int, leaves: list[Any] | None) -> tuple[int, BaseException] | None:
    """Check leaves ``start..stop-1`` of tree ``i`` in order: None if all hold, else the index and
    failure of the first that fails."""
    tree = _TREES[i]
    rule = _RULES.get(i)
    if rule is None:
        rule = _RULES[i] = tree.owner.leaf_rule(tree.kind)
    if leaves is None:
        leaves = tree.leaves[start:stop]
    for k, leaf in enumerate(leaves):
        try:
            rule(leaf)
        except Exception as exc:  # noqa: BLE001 - re-raised in the parent, in pre-order
            return start + k, exc
    return None


# ---------------------------------------------------------------- in the checking process ----
def _method() -> str:
    if START_METHOD is not None:
        return START_METHOD
    if sys.platform.startswith("linux") and threading.active_count() == 1:
        return "fork"
    return "spawn"


def _slices(costs: list[float], unit: float) -> list[tuple[int, int]]:
    out, start, acc = [], 0, 0.0
    for k, c in enumerate(costs):
        acc += c
        if acc >= unit:
            out.append((start, k + 1))
            start, acc = k + 1, 0.0
    if start < len(costs):
        out.append((start, len(costs)))
    return out


class Pool:
    """``jobs`` worker processes checking the leaves of ``trees`` (all submitted at once, in
    order); :meth:`result` waits for one tree. Use as a context manager (the workers are shut down
    on exit, pending slices cancelled)."""

    def __init__(self, trees: list[Tree], jobs: int) -> None:
        self.trees = trees
        method = _method()
        self._fork = method == "fork"
        if self._fork:  # the workers inherit the trees (gc.freeze() before the fork measured slower)
            initargs: tuple[Any, ...] = (trees, None, ctx.prec)
        else:
            initargs = (None, pickle.dumps(trees, protocol=pickle.HIGHEST_PROTOCOL), ctx.prec)
        try:
            self._pool = ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context(method),
                                             initializer=_start, initargs=initargs)
        except (OSError, ValueError) as exc:
            raise Unavailable(str(exc)) from exc
        total = sum(sum(t.costs) for t in trees)
        unit = max(SLICE_SECONDS, min(SLICE_MAX_SECONDS, total / (jobs * SLICES_PER_WORKER)), total / (jobs * 64))
        self._futures: list[list[Future[Any]]] = []
        self._bounds: list[list[tuple[int, int]]] = []
        try:
            for i, t in enumerate(trees):
                self._bounds.append(_slices(t.costs, unit))
                self._futures.append([self._pool.submit(_check, i, a, b, None if self._fork else t.leaves[a:b])
                                      for a, b in self._bounds[-1]])
        except (OSError, BrokenExecutor) as exc:
            self.close()
            raise Unavailable(str(exc)) from exc
        except BaseException:
            self.close()
            raise

    def result(self, i: int, tick: Callable[[int], None] | None = None) -> None:
        """Wait for tree ``i``: raise the failure of its first failing leaf (pre-order), else its
        walk's error, else return; :class:`Unavailable` if the workers died. ``tick(k)`` is called
        as each slice of ``k`` leaves is found to hold, in pre-order (progress only)."""
        for fut, (a, b) in zip(self._futures[i], self._bounds[i]):
            try:
                found = fut.result()
            except (OSError, BrokenExecutor) as exc:
                self.close()
                raise Unavailable(str(exc)) from exc
            if found is not None:
                self.close()
                raise found[1]
            if tick is not None:
                tick(b - a)
        if self.trees[i].error is not None:
            self.close()
            raise self.trees[i].error

    def close(self) -> None:
        """Shut the workers down (pending slices are cancelled)."""
        self._pool.shutdown(wait=True, cancel_futures=True)

    def __enter__(self) -> Pool:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
