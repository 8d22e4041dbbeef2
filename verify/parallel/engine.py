r"""Where the tree-shaped stages run: in this process, on a local Dask cluster, or on a remote one.

Every stage that is a tree (or a batch) of independent subproblems submits its work through an
:class:`Engine`: ``engine.map(task, context, items)`` evaluates ``task(context.value, item)`` for
every item and returns the results **in the order of the items**. Stages merge those results in
their own order (pre-order for trees), so a certificate never depends on which worker ran what,
nor on when it finished: it is byte-identical in process, on one worker or on many (tested).

Three engines:

:class:`InProcess` (the default; no Dask needed)
    runs the tasks one after the other in this process.
:class:`DaskEngine` with ``workers=N``
    starts a :class:`distributed.LocalCluster` of ``N`` single-threaded worker processes when the
    first map large enough to need it arrives (small maps run here: a certificate of seconds pays
    no start-up), and stops it on :meth:`Engine.close`.
:class:`DaskEngine` with ``scheduler=ADDRESS``
    connects to an existing scheduler (``dask scheduler`` / ``dask worker``, dask-jobqueue,
    Kubernetes) at once, so that an unreachable address is a one-line error (exit 2) before any
    work starts. The workers need this package installed (same version) and nothing else: the
    tasks carry the model, network and gain as data, never as paths.

Faults: a task is a pure function of its arguments, so when a worker dies Dask recomputes the
tasks it held on another worker (``allowed-failures``), and the result is unchanged (tested by
killing a worker process mid-run). A task that raises re-raises here, the first one in item order.

Task sizes: Dask spends about 2 ms per task here (measured with 2,000 empty tasks on two local
workers, `bench/bench_parallel.py`); stages cut their work into units of tens of milliseconds or
more and submit several units per worker, so that the scheduler's own load balancing (work
stealing of queued tasks) keeps the workers busy.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import math
import os
import pickle
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any, Generic, NoReturn, TypeVar

from verify.errors import InputError, SolverError, VerifyError, first_line

__all__ = [
    "HOLE",
    "DaskEngine",
    "Pending",
    "Engine",
    "InProcess",
    "Shared",
    "chunked",
    "open_engine",
    "split_forest",
]

logger = logging.getLogger(__name__)

T = TypeVar("T")
R = TypeVar("R")
C = TypeVar("C")

#: Seconds to wait for a scheduler given by address before giving up (exit 2).
CONNECT_TIMEOUT = 5.0

_counter = itertools.count()


class Shared(Generic[C]):
    """A task context built once per process: ``Shared(build, *args)`` pickles only ``build`` (a
    module-level function) and ``args`` (plain data: a model, a network, a gain), and each process
    calls ``build(*args)`` once and keeps the value for the tasks of the same map.

    This is how objects that do not pickle (arb balls, compiled evaluators) reach the workers:
    their recipe travels instead. In process, ``Shared.of(value)`` wraps an already built value.
    """

    __slots__ = ("_build", "_args", "_token", "_value")

    def __init__(self, build: Callable[..., C], *args: Any) -> None:
        self._build = build
        self._args = args
        self._token = f"{os.getpid()}-{time.time_ns()}-{next(_counter)}"
        self._value: C | None = None

    @classmethod
    def of(cls, value: C, build: Callable[..., C] | None = None, *args: Any) -> Shared[C]:
        """A context whose value in this process is ``value`` (built elsewhere by ``build(*args)``)."""
        s: Shared[C] = cls(build if build is not None else _unbuildable, *args)
        s._value = value
        return s

    @property
    def value(self) -> C:
        """The built value (built on first use in this process, then cached)."""
        if self._value is None:
            cached = _CACHE.get(self._token)
            if cached is None:
                cached = self._build(*self._args)
                _CACHE.put(self._token, cached)
            self._value = cached
        return self._value

    def __getstate__(self) -> tuple[Any, ...]:
        if self._build is _unbuildable:
            raise TypeError("this task context has no recipe: it cannot leave the process")
        return (self._build, self._args, self._token)

    def __setstate__(self, state: tuple[Any, ...]) -> None:
        self._build, self._args, self._token = state
        self._value = None


def _unbuildable(*_: Any) -> Any:  # pragma: no cover - guarded by __getstate__
    raise TypeError("no recipe")


class _Cache:
    """The few most recent task contexts of this (worker) process."""

    def __init__(self, size: int = 4) -> None:
        self.size = size
        self.items: dict[str, Any] = {}
        self.lock = threading.Lock()

    def get(self, key: str) -> Any:
        with self.lock:
            return self.items.get(key)

    def put(self, key: str, value: Any) -> None:
        with self.lock:
            self.items[key] = value
            while len(self.items) > self.size:
                self.items.pop(next(iter(self.items)))


_CACHE = _Cache()


def _run_chunk(task: Callable[[Any, Any], Any], context: Shared[Any], chunk: bytes) -> bytes:
    # one pickle each way: Dask's own serialisation costs ~50 us per small array inside a chunk
    ctx = context.value
    return pickle.dumps([task(ctx, item) for item in pickle.loads(chunk)], protocol=pickle.HIGHEST_PROTOCOL)


def chunked(items: Sequence[T], size: int) -> list[Sequence[T]]:
    """``items`` cut into consecutive pieces of at most ``size``."""
    size = max(1, int(size))
    return [items[k:k + size] for k in range(0, len(items), size)]


class Engine:
    """Runs the independent subproblems of a stage; results come back in the order of the items.

    Attributes
    ----------
    workers
        The parallelism the engine offers (1 in process); stages use it to size their work units,
        never to change what they compute.
    """

    workers: int = 1
    name: str = "in-process"

    def map(self, task: Callable[[C, T], R], context: Shared[C], items: Sequence[T], *,
            cost: float | None = None, progress: Callable[[int, int], None] | None = None) -> list[R]:
        """``[task(context.value, item) for item in items]``, possibly on other processes.

        Parameters
        ----------
        task
            A module-level function (it is pickled by reference), pure in its arguments.
        context
            The shared argument (:class:`Shared`), built once per process.
        items
            The work items (picklable).
        cost
            Estimated seconds per item (``None``: unknown); maps whose estimated total is small
            run in process (:data:`START_ABOVE_SECONDS`, :data:`REMOTE_ABOVE_SECONDS`).
        progress
            Called as ``progress(done, total)`` (items) as results arrive.
        """
        raise NotImplementedError

    def explore(self, task: Callable[[C, T], tuple[list[Any], list[T]]], context: Shared[C], roots: Sequence[T], *,
                progress: Callable[[int, int], None] | None = None, limit: int | None = None) -> list[list[Any]]:
        """Complete pre-order lists of trees explored by pieces.

        ``task(context.value, root)`` explores the subtree at ``root`` as far as it likes and
        returns ``(entries, holes)``: its pre-order entries, with one :data:`HOLE` where each
        unexplored subtree belongs, and those subtrees' roots (in the order of the holes). Holes
        are explored in turn (on any worker, as soon as they are known); the result for each root
        is its pre-order list with every hole filled. It depends only on what ``task`` computes,
        never on the order in which pieces finish: this is how a large subtree found late is
        shared out among idle workers without changing the tree. More than ``limit`` entries in
        all raise :class:`~verify.errors.SolverError`.
        """
        pieces: dict[int, tuple[list[Any], list[int]]] = {}
        ids = itertools.count()
        top = [next(ids) for _ in roots]
        done = [0, len(top), 0]

        def record(pid: int, result: tuple[list[Any], list[T]]) -> list[tuple[int, T]]:
            entries, holes = result
            hole_ids = [next(ids) for _ in holes]
            if sum(1 for e in entries if is_hole(e)) != len(holes):
                raise VerifyError("parallel: a tree piece returned a different number of holes and subtrees")
            done[2] += len(entries) - len(holes)
            if limit is not None and done[2] > limit:
                raise SolverError(f"parallel: the tree has more than {limit} entries")
            pieces[pid] = (entries, hole_ids)
            done[0] += 1
            done[1] += len(holes)
            if progress is not None:
                progress(done[0], done[1])
            return list(zip(hole_ids, holes))

        self._explore(task, context, list(zip(top, roots)), record)
        return [_assemble(pieces, pid) for pid in top]

    def _explore(self, task: Callable[[C, T], Any], context: Shared[C], work: list[tuple[int, T]],
                 record: Callable[[int, Any], list[tuple[int, T]]]) -> None:
        _explore_here(task, context, work, record)

    def pieces(self, total: int, cost: float) -> list[tuple[int, int]]:
        """How to cut ``total`` vectorised items of ``cost`` seconds each into work units:
        consecutive ``(start, stop)`` ranges (one range in process)."""
        return [(0, total)] if total else []

    def submit(self, fn: Callable[..., R], *args: Any, **kwargs: Any) -> Pending[R]:
        """``fn(*args, **kwargs)`` to be collected later with :meth:`Pending.result`: on a worker
        while the caller goes on if workers are running already, else here, when the result is
        asked for (so that in process nothing changes order). ``fn`` is module-level and pure."""
        return Pending(fn, args, kwargs)

    def close(self) -> None:
        """Release the workers (idempotent)."""

    def release(self) -> None:
        """Stop the processes this engine started, for now (a local cluster), so that the caller has
        the cores and runs one thread; they start again on the next map that needs them. Nothing
        here (and for a scheduler the engine does not own)."""

    def describe(self) -> str:
        """One line for logs and certificates' provenance: what ran the work."""
        return self.name

    def __enter__(self) -> Engine:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


class Pending(Generic[R]):
    """A call started by :meth:`Engine.submit`; :meth:`result` waits for it (or runs it here)."""

    def __init__(self, fn: Callable[..., R], args: tuple[Any, ...], kwargs: dict[str, Any], future: Any = None) -> None:
        self._fn, self._args, self._kwargs, self._future = fn, args, kwargs, future

    def result(self) -> R:
        """The call's value (its exception, raised here)."""
        if self._future is None:
            return self._fn(*self._args, **self._kwargs)
        try:
            return pickle.loads(self._future.result())
        finally:
            self._future.release()


def _run_call(fn: Callable[..., Any], payload: bytes) -> bytes:
    args, kwargs = pickle.loads(payload)
    return pickle.dumps(fn(*args, **kwargs), protocol=pickle.HIGHEST_PROTOCOL)


#: Marks, in a tree piece's pre-order entries, where an unexplored subtree belongs (:meth:`Engine.explore`).
HOLE = "\x00hole"


def split_forest(rest: list[T]) -> list[list[T]]:
    """The unexplored subtrees of a piece (in pre-order) as at most two forests: the ones next in
    pre-order (near the leaves, small) and the rest (near the root, large), so that every piece
    is a budget's worth of work and large subtrees keep being shared out."""
    if len(rest) <= 1:
        return [rest]
    h = len(rest) // 2
    return [rest[:h], rest[h:]]


def is_hole(e: Any) -> bool:
    """Whether a pre-order entry is a :data:`HOLE`."""
    return isinstance(e, str) and e == HOLE  # equality: a pickled copy is another object


def _assemble(pieces: dict[int, tuple[list[Any], list[int]]], pid: int) -> list[Any]:
    out: list[Any] = []
    stack: list[tuple[list[Any], list[int], int, int]] = []  # (entries, holes, position, next hole)
    entries, holes = pieces.pop(pid)
    pos = nxt = 0
    while True:
        while pos < len(entries):
            e = entries[pos]
            pos += 1
            if is_hole(e):
                stack.append((entries, holes, pos, nxt + 1))
                entries, holes = pieces.pop(holes[nxt])
                pos = nxt = 0
                continue
            out.append(e)
        if not stack:
            return out
        entries, holes, pos, nxt = stack.pop()


class InProcess(Engine):
    """The default engine: every task in this process, in item order."""

    def map(self, task: Callable[[C, T], R], context: Shared[C], items: Sequence[T], *,
            cost: float | None = None, progress: Callable[[int, int], None] | None = None) -> list[R]:
        """Every item here, in order (:meth:`Engine.map`)."""
        ctx = context.value
        out: list[R] = []
        total = len(items)
        step = max(1, total // 100)
        for k, item in enumerate(items):
            out.append(task(ctx, item))
            if progress is not None and ((k + 1) % step == 0 or k + 1 == total):
                progress(k + 1, total)
        return out


#: Dask settings of the local cluster's workers (a remote cluster's workers are configured by whoever
#: starts them: ``dask worker --nthreads 1``, and ``DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False``).
WORKER_CONFIG = {"distributed.worker.profile.enabled": False}

#: A local cluster is started for the first map estimated at this many seconds or more; smaller
#: ones run in process (no start-up, no transfer): the answer is the same either way.
START_ABOVE_SECONDS = 0.5
#: Once workers are up (or on a remote scheduler), maps estimated below this run in process.
REMOTE_ABOVE_SECONDS = 0.03
#: Target seconds of one task (a chunk of items): large against Dask's ~2 ms per task.
TASK_SECONDS = 0.25
#: Work is not cut into units below this many seconds (Dask's ~2 ms a task stays under 20 %).
MIN_TASK_SECONDS = 0.01
#: Chunks per worker at least, so that the scheduler can balance uneven chunks.
CHUNKS_PER_WORKER = 4


class DaskEngine(Engine):
    """Tasks on Dask workers: a local cluster of ``workers`` processes, or the scheduler at ``scheduler``.

    Parameters
    ----------
    workers
        Start a :class:`distributed.LocalCluster` of this many single-threaded processes (on the
        first map that needs it).
    scheduler
        Address of a running scheduler (``tcp://host:8786``); connected at once.
    eager
        Send every map and tree piece to the workers, however small (tests: the small problems
        of the test suite then exercise the distributed paths).
    timeout
        Seconds to wait for the scheduler at ``scheduler``.
    """

    def __init__(self, *, workers: int | None = None, scheduler: str | None = None, eager: bool = False,
                 timeout: float = CONNECT_TIMEOUT) -> None:
        if (workers is None) == (scheduler is None):
            raise InputError("parallel: give exactly one of workers (a local cluster) and scheduler (an address)")
        if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
            raise InputError(f"--workers: expected an integer >= 1, found {workers!r}")
        try:
            import distributed  # noqa: F401
        except ImportError as exc:
            raise InputError("--workers/--scheduler: Dask is not installed (pip install 'flatcert[distributed]')") from exc
        self._n = workers
        self._address = scheduler
        self._eager = eager
        self._timeout = timeout
        #: What went where: maps kept in process, maps and tasks sent, tree pieces sent.
        self.stats = {"local_maps": 0, "maps": 0, "tasks": 0, "pieces": 0}
        self._client: Any = None
        self._cluster: Any = None
        self._lock = threading.Lock()
        self.name = f"dask LocalCluster, {workers} workers" if workers is not None else f"dask scheduler {scheduler}"
        self.workers = workers if workers is not None else 1
        if scheduler is not None:
            self._connect()

    # ---- life cycle
    def _connect(self) -> None:
        from distributed import Client

        _quiet_dask()
        _probe(self._address, self._timeout)
        try:
            self._client = Client(self._address, timeout=self._timeout, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise InputError(f"--scheduler {self._address}: cannot reach the Dask scheduler ({first_line(exc)})") from exc
        except ValueError as exc:
            raise InputError(f"--scheduler {self._address}: not a scheduler address ({first_line(exc)})") from exc
        n = len(self._client.scheduler_info(n_workers=-1).get("workers", {}))
        self.workers = max(1, n)
        logger.info("connected to %s (%d workers)", self._address, n)

    def _start(self) -> Any:
        with self._lock:
            if self._client is None:
                from distributed import Client, LocalCluster

                _quiet_dask()
                t0 = time.perf_counter()
                import dask

                # the workers' statistical profiler samples the task thread every 10 ms and takes
                # the GIL to do it: measured 1.3-1.6x slower tasks with it on
                dask.config.set(WORKER_CONFIG)
                self._cluster = LocalCluster(n_workers=self._n, threads_per_worker=1, processes=True,
                                             dashboard_address=":0", worker_dashboard_address=None,
                                             silence_logs=logging.CRITICAL)
                self._client = Client(self._cluster, set_as_default=False)
                logger.info("started a local Dask cluster of %d workers (%.2fs)", self._n, time.perf_counter() - t0)
            return self._client

    @property
    def client(self) -> Any:
        """The :class:`distributed.Client` (starting the local cluster if needed)."""
        return self._start() if self._client is None else self._client

    def close(self) -> None:
        """Close the client and stop the local cluster, if one was started (idempotent)."""
        with self._lock:
            client, cluster = self._client, self._cluster
            self._client = self._cluster = None
        if client is not None:
            st = self.stats
            logger.info("%s: %d tasks in %d maps, %d tree pieces; %d small maps kept in process",
                        self.name, st["tasks"], st["maps"], st["pieces"], st["local_maps"])
        with contextlib.suppress(Exception):
            if client is not None:
                client.close()
        with contextlib.suppress(Exception):
            if cluster is not None:
                cluster.close()

    def release(self) -> None:
        """Stop the local cluster, if this engine started one (:meth:`Engine.release`): it starts
        again on the next map or tree that needs it. A scheduler's workers are not this engine's to
        stop: nothing then."""
        if self.local:
            self.close()

    @property
    def local(self) -> bool:
        """Whether the workers are a local cluster started by this engine (``workers=N``)."""
        return self._address is None

    def worker_pids(self) -> list[int]:
        """Process ids of the workers (for tests that kill one)."""
        return sorted(self.client.run(os.getpid).values())

    # ---- work
    def pieces(self, total: int, cost: float) -> list[tuple[int, int]]:
        """Several ranges per worker for work worth sending (:meth:`Engine.pieces`)."""
        if total == 0:
            return []
        if self._local(cost * total):
            return [(0, total)]
        n = self._chunks(total, cost * total)
        edges = [total * k // n for k in range(n + 1)]
        return [(edges[k], edges[k + 1]) for k in range(n)]

    def _local(self, seconds: float) -> bool:
        """Whether work estimated at ``seconds`` is better done in process."""
        if self._eager:
            return False
        return seconds < (START_ABOVE_SECONDS if self._client is None else REMOTE_ABOVE_SECONDS)

    def _chunks(self, total: int, seconds: float) -> int:
        """Work units for ``total`` items taking ``seconds`` in all: several per worker, none
        shorter than :data:`MIN_TASK_SECONDS` nor, where there is enough work, longer than
        :data:`TASK_SECONDS`."""
        n = self._live_workers(self.client) * CHUNKS_PER_WORKER
        if math.isfinite(seconds) and not self._eager:
            n = max(min(n, int(seconds / MIN_TASK_SECONDS)), int(seconds / TASK_SECONDS))
        return max(1, min(n, total))

    def submit(self, fn: Callable[..., R], *args: Any, **kwargs: Any) -> Pending[R]:
        """On a worker if the workers are up (never starting a local cluster for it), else later
        here (:meth:`Engine.submit`)."""
        if self._client is None:
            return Pending(fn, args, kwargs)
        self.stats["tasks"] += 1
        payload = pickle.dumps((args, kwargs), protocol=pickle.HIGHEST_PROTOCOL)
        return Pending(fn, args, kwargs, self._client.submit(_run_call, fn, payload, pure=False))

    def _live_workers(self, client: Any) -> int:
        return max(1, len(client.scheduler_info(n_workers=-1).get("workers", {})) or self.workers)

    def map(self, task: Callable[[C, T], R], context: Shared[C], items: Sequence[T], *,
            cost: float | None = None, progress: Callable[[int, int], None] | None = None) -> list[R]:
        """Chunks of items as Dask tasks, results in item order (:meth:`Engine.map`)."""
        total = len(items)
        if total == 0:
            return []
        if cost is not None and self._local(cost * total):
            self.stats["local_maps"] += 1
            return InProcess().map(task, context, items, progress=progress)
        client = self.client
        n = self._chunks(total, math.inf if cost is None else cost * total)
        chunks = chunked(items, -(-total // n))
        self.stats["maps"] += 1
        self.stats["tasks"] += len(chunks)
        from distributed import as_completed

        futures = [client.submit(_run_chunk, task, context, pickle.dumps(list(ch), protocol=pickle.HIGHEST_PROTOCOL), pure=False)
                   for ch in chunks]
        index = {f.key: k for k, f in enumerate(futures)}
        results: list[list[R] | None] = [None] * len(chunks)
        errors: dict[int, BaseException] = {}
        done = 0
        try:
            for fut in as_completed(futures, loop=client.loop):
                k = index[fut.key]
                if fut.status == "error":
                    errors[k] = fut.exception()
                    continue
                results[k] = pickle.loads(fut.result())
                done += len(chunks[k])
                if progress is not None:
                    progress(done, total)
        finally:
            for f in futures:
                f.release()
        if errors:
            _reraise(errors[min(errors)])
        return [r for part in results for r in part]  # type: ignore[union-attr]

    def _explore(self, task: Callable[[C, T], Any], context: Shared[C], work: list[tuple[int, T]],
                 record: Callable[[int, Any], list[tuple[int, T]]]) -> None:
        from distributed import as_completed

        # pieces run here until they have taken START_ABOVE_SECONDS: a small tree never reaches the cluster
        if self._client is None and not self._eager:
            work = _explore_here(task, context, work, record, START_ABOVE_SECONDS)
            if not work:
                return
        client = self.client
        owner: dict[str, int] = {}

        def submit(pid: int, root: T) -> Any:
            self.stats["pieces"] += 1
            fut = client.submit(_run_one, task, context, pickle.dumps(root, protocol=pickle.HIGHEST_PROTOCOL), pure=False)
            owner[fut.key] = pid
            return fut

        pending = as_completed([submit(pid, root) for pid, root in work], loop=client.loop)
        failures: list[tuple[int, BaseException]] = []
        for fut in pending:
            pid = owner.pop(fut.key)
            if fut.status == "error":
                failures.append((pid, fut.exception()))
                fut.release()
                continue
            result = pickle.loads(fut.result())
            fut.release()
            if failures:
                continue
            for hid, root in record(pid, result):
                pending.add(submit(hid, root))
        if failures:
            _reraise(min(failures, key=lambda f: f[0])[1])


def _explore_here(task: Callable[[C, T], Any], context: Shared[C], work: list[tuple[int, T]],
                  record: Callable[[int, Any], list[tuple[int, T]]], seconds: float = math.inf) -> list[tuple[int, T]]:
    """Explore pieces in this process, depth first, until none is left or ``seconds`` have
    passed; returns the pieces not explored (in ``work``'s order)."""
    ctx = context.value
    queue = list(reversed(work))
    t0 = time.perf_counter()
    while queue and time.perf_counter() - t0 < seconds:
        pid, root = queue.pop()
        queue.extend(reversed(record(pid, task(ctx, root))))
    return queue[::-1]


def _reraise(exc: BaseException) -> NoReturn:
    """A task's exception in the coordinator: the toolkit's own errors and the builtins that carry a
    message as they are, anything else (a worker's own failure) as a one-line VerifyError."""
    if isinstance(exc, (VerifyError, ArithmeticError, ValueError, TypeError)):
        raise exc
    raise VerifyError(f"parallel: a task failed on a worker: {first_line(exc)}") from exc


def _run_one(task: Callable[[Any, Any], Any], context: Shared[Any], root: bytes) -> bytes:
    return pickle.dumps(task(context.value, pickle.loads(root)), protocol=pickle.HIGHEST_PROTOCOL)


def _probe(address: str, timeout: float) -> None:
    """Fail at once on a TCP address where nothing listens (Dask's client would retry until its
    timeout): one line, exit 2."""
    import socket
    from urllib.parse import urlsplit

    if "://" not in address:
        address = "tcp://" + address
    parts = urlsplit(address)
    if parts.scheme not in ("tcp", "tls"):
        return  # other transports (inproc, ucx): Dask's own connection attempt decides
    try:
        host, port = parts.hostname, parts.port
    except ValueError as exc:
        raise InputError(f"--scheduler {address}: not a scheduler address ({exc})") from None
    if not host or port is None:
        raise InputError(f"--scheduler {address}: expected tcp://HOST:PORT")
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except OSError as exc:
        raise InputError(f"--scheduler {address}: cannot reach the Dask scheduler ({exc.strerror or exc})") from None


def _quiet_dask() -> None:
    """Dask's own logging is for operators of a cluster; a command's stderr is for its user."""
    for name in ("distributed", "distributed.nanny", "distributed.scheduler", "distributed.worker",
                 "distributed.core", "distributed.http.proxy", "distributed.utils_perf"):
        logging.getLogger(name).setLevel(logging.ERROR)


@contextlib.contextmanager
def open_engine(workers: int | None = None, scheduler: str | None = None) -> Iterator[Engine]:
    """The engine for ``--workers N`` / ``--scheduler ADDRESS`` (neither: :class:`InProcess`), closed on exit."""
    engine: Engine = InProcess() if workers is None and scheduler is None else DaskEngine(workers=workers, scheduler=scheduler)
    try:
        yield engine
    finally:
        engine.close()
