"""The execution layer (verify.parallel): results in item order on every engine, trees assembled
from pieces in pre-order, errors from workers, an unreachable scheduler refused at once.

One two-worker LocalCluster serves the module (``eager``: every map and piece goes to the
workers, however small, so that these small problems exercise the distributed paths)."""

from __future__ import annotations

import pytest

pytest.importorskip("distributed")

from verify.errors import IllPosedError, InputError, SolverError  # noqa: E402
from verify.parallel import HOLE, DaskEngine, InProcess, Shared, open_engine  # noqa: E402


def _ctx(k: int) -> dict[str, int]:
    return {"k": k}


def _square(ctx: dict[str, int], x: int) -> int:
    return x * x + ctx["k"]


def _fail_on(ctx: dict[str, int], x: int) -> int:
    if x in (7, 3):
        raise IllPosedError(f"item {x} is ill posed")
    return x


def _tree(ctx: dict[str, int], item: tuple[int, int]) -> tuple[list[object], list[tuple[int, int]]]:
    """A complete binary tree of the given depth, its leaves labelled by their path, explored
    ``ctx["k"]`` levels at a time."""
    depth, label0 = item
    budget = ctx["k"]
    entries: list[object] = []
    holes: list[tuple[int, int]] = []

    def rec(d: int, b: int, label: int) -> None:
        if d == 0:
            entries.append(-label)
            return
        if b == 0:
            entries.append(HOLE)
            holes.append((d, label))
            return
        entries.append(d)
        rec(d - 1, b - 1, 2 * label)
        rec(d - 1, b - 1, 2 * label + 1)

    rec(depth, budget, label0)
    return entries, holes


def _whole(depth: int) -> list[object]:
    return InProcess().explore(_tree, Shared(_ctx, 10**6), [(depth, 1)])[0]


@pytest.fixture(scope="module")
def cluster():
    with DaskEngine(workers=2, eager=True) as eng:
        yield eng


def test_map_order_and_values_match_in_process(cluster):
    items = list(range(500))
    ctx = Shared(_ctx, 3)
    assert cluster.map(_square, ctx, items) == InProcess().map(_square, ctx, items) == [x * x + 3 for x in items]
    assert cluster.map(_square, ctx, []) == []
    assert len(cluster.worker_pids()) == 2


def test_map_progress_reaches_the_total(cluster):
    seen: list[tuple[int, int]] = []
    cluster.map(_square, Shared(_ctx, 0), list(range(40)), progress=lambda d, t: seen.append((d, t)))
    assert seen and seen[-1] == (40, 40) and all(t == 40 for _, t in seen)


def test_a_failing_task_raises_the_first_error_in_item_order(cluster):
    with pytest.raises(IllPosedError, match="item 3"):
        cluster.map(_fail_on, Shared(_ctx, 0), list(range(10)))
    with pytest.raises(IllPosedError, match="item 3"):
        InProcess().map(_fail_on, Shared(_ctx, 0), list(range(10)))


@pytest.mark.parametrize("budget", [1, 2, 3])
def test_explore_assembles_pieces_in_preorder(cluster, budget):
    ctx = Shared(_ctx, budget)
    want = _whole(7)
    assert len(want) == 2**8 - 1
    for eng in (InProcess(), cluster):
        got = eng.explore(_tree, ctx, [(7, 1), (2, 1)])
        assert got[0] == want and got[1] == _whole(2)


def test_explore_limit(cluster):
    with pytest.raises(SolverError, match="more than 50 entries"):
        cluster.explore(_tree, Shared(_ctx, 2), [(9, 1)], limit=50)


def test_shared_without_recipe_stays_in_process(cluster):
    local = Shared.of({"k": 1})
    assert InProcess().map(_square, local, [2]) == [5]
    with pytest.raises(Exception):
        cluster.map(_square, local, [2])


def test_unreachable_scheduler_is_refused_before_any_work():
    with pytest.raises(InputError, match="--scheduler tcp://127.0.0.1:9: cannot reach the Dask scheduler"):
        DaskEngine(scheduler="tcp://127.0.0.1:9", timeout=1.0)


def test_bad_options():
    with pytest.raises(InputError, match="--workers"):
        DaskEngine(workers=0)
    with pytest.raises(InputError, match="exactly one"):
        DaskEngine(workers=2, scheduler="tcp://127.0.0.1:9")
    with open_engine() as eng:
        assert isinstance(eng, InProcess) and eng.workers == 1


def test_local_engine_starts_no_cluster_for_small_work():
    eng = DaskEngine(workers=2)
    try:
        assert eng.map(_square, Shared(_ctx, 0), list(range(10)), cost=1e-4) == [x * x for x in range(10)]
        assert eng.pieces(1000, 1e-5) == [(0, 1000)]
        assert eng._client is None  # nothing was started
    finally:
        eng.close()


def test_release_stops_a_local_cluster_until_it_is_needed_again():
    """release() (before the kernel check of a run) stops the local cluster this engine started, so
    the process is left to the kernel's own pool; the next map starts a cluster again; an engine
    that started none, and the kernel's job count, are unaffected."""
    from verify.certify.outcome import kernel_jobs

    eng = DaskEngine(workers=2, eager=True)
    try:
        ctx = Shared(_ctx, 1)
        assert eng.map(_square, ctx, [1, 2, 3]) == [2, 5, 10] and eng._client is not None
        pids = eng.worker_pids()
        assert kernel_jobs(eng) == 2 and eng._client is None and eng._cluster is None
        eng.release()  # idempotent
        assert eng.map(_square, ctx, [4]) == [17] and eng._client is not None
        assert eng.worker_pids() != pids  # new worker processes
    finally:
        eng.close()
    InProcess().release()
    assert kernel_jobs(InProcess()) == 1


def _add(a: int, b: int = 0) -> int:
    return a + b


def test_submit_runs_on_a_running_cluster_or_later_here(cluster):
    assert cluster.submit(_add, 2, b=3).result() == 5
    with pytest.raises(ZeroDivisionError):
        cluster.submit(divmod, 1, 0).result()
    lazy = InProcess().submit(_add, 1, b=1)
    assert lazy.result() == 2
    idle = DaskEngine(workers=2)
    try:
        assert idle.submit(_add, 4).result() == 4 and idle._client is None  # no cluster started for it
    finally:
        idle.close()
