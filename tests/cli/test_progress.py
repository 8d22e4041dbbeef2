"""Live progress (issue 15): the bar's modes, plain lines off a terminal, a live display on one,
stage lines on stdout, the monotone epsilon measure, and the library's callbacks (kernel check,
training refit, audit) that change nothing they report on."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import verify.check.pool as pool
import verify.cli.progress as progress_mod
from verify.check import CheckFailure, check_certificate, check_error_bound, load_exact
from verify.cli.common import Progress, get_progress_mode, set_progress_mode
from verify.epsilon.search import RatioProgress

ROOT = Path(__file__).resolve().parents[2]
PROOFS = ROOT / "proofs"


@pytest.fixture(autouse=True)
def mode() -> Iterator[None]:
    """Every test starts in the default mode and leaves it so."""
    set_progress_mode("auto")
    yield
    set_progress_mode("auto")


@pytest.fixture()
def clock(monkeypatch: pytest.MonkeyPatch) -> list[float]:
    """The bar's clock, set by the test (``now[0]``): no timed assertions."""
    now = [0.0]
    monkeypatch.setattr(progress_mod, "_clock", lambda: now[0])
    return now


# -- modes ---------------------------------------------------------------------------------------
def test_auto_off_a_terminal_writes_nothing(capsys: pytest.CaptureFixture[str]) -> None:
    assert not sys.stderr.isatty()  # capsys: not a terminal
    bar = Progress("certifying")
    bar.stage("epsilon", 0.3)
    bar.close()
    assert capsys.readouterr() == ("", "")


def test_off_writes_nothing_even_when_asked_by_no_one(capsys: pytest.CaptureFixture[str]) -> None:
    set_progress_mode("off")
    assert get_progress_mode() == "off"
    bar = Progress("certifying")
    bar.stage("epsilon", 0.3)
    bar.counter("kernel check", "leaves")(3, 4)
    bar.close()
    assert capsys.readouterr().err == ""


def test_enabled_overrides_the_mode(capsys: pytest.CaptureFixture[str]) -> None:
    set_progress_mode("off")
    Progress("a", enabled=True)(0.5)
    set_progress_mode("on")
    Progress("b", enabled=False)(0.5)
    err = capsys.readouterr().err
    assert "a:  50%" in err and "b:" not in err


def test_bad_mode_is_refused() -> None:
    with pytest.raises(ValueError, match="progress mode: expected one of auto, on, off, found 'yes'"):
        set_progress_mode("yes")  # type: ignore[arg-type]
    assert get_progress_mode() == "auto"


# -- plain lines (mode "on" off a terminal) ------------------------------------------------------------
def test_on_gives_readable_plain_lines(capsys: pytest.CaptureFixture[str], clock: list[float]) -> None:
    set_progress_mode("on")
    bar = Progress("certifying")
    bar.stage("epsilon", 0.1)        # first update of a stage: written
    clock[0] = 0.2
    bar.stage("epsilon", 0.4)        # within 0.5 s of the last line: not written
    clock[0] = 0.7
    bar.stage("epsilon", 0.5, "12 boxes")
    bar.stage("epsilon", 0.5)        # unchanged: not written
    clock[0] = 10.5
    bar.stage("epsilon", 0.5)        # unchanged, 9.8 s without a line: not yet
    clock[0] = 11.0
    bar.stage("epsilon", 0.5)        # unchanged, but 10 s without a line: written (alive)
    clock[0] = 12.0
    bar.stage("inclusion proof", 1.0)  # a new stage ends the previous one
    bar.close()
    err = capsys.readouterr().err
    assert err.splitlines() == [
        "certifying (epsilon):  10% (0.0 s)",
        "certifying (epsilon):  50%, 12 boxes (0.7 s)",
        "certifying (epsilon):  50%, 12 boxes (11.0 s)",
        "certifying (epsilon): ended at 50%, 12 boxes (12.0 s)",
        "certifying (inclusion proof): 100% (0.0 s)",
        "certifying (inclusion proof): done (0.0 s)",
    ]
    assert "\r" not in err and "\x1b" not in err


def test_a_bar_never_goes_backwards(capsys: pytest.CaptureFixture[str], clock: list[float]) -> None:
    bar = Progress("run", enabled=True)
    bar(0.6)
    clock[0] = 1.0
    bar(0.2)     # an estimate that moved back: still 60 %
    clock[0] = 2.0
    bar(math.nan)  # not a number: ignored
    clock[0] = 3.0
    bar(7.0)     # clipped
    bar.close()
    assert capsys.readouterr().err.splitlines() == ["run:  60% (0.0 s)", "run: 100% (3.0 s)", "run: done (3.0 s)"]


def test_counter_shows_counts(capsys: pytest.CaptureFixture[str]) -> None:
    bar = Progress("verify check", enabled=True)
    report = bar.counter("kernel check", "leaves")
    report(3, 4)
    bar.close()
    bar.close()  # again: nothing more
    assert capsys.readouterr().err.splitlines() == ["verify check (kernel check):  75%, 3/4 leaves (0.0 s)",
                                                    "verify check (kernel check): ended at 75%, 3/4 leaves (0.0 s)"]


def test_context_manager_closes(capsys: pytest.CaptureFixture[str]) -> None:
    with Progress("t", enabled=True) as bar:
        bar(1.0)
    assert capsys.readouterr().err.endswith("t: done (0.0 s)\n")


# -- stage lines on stdout -----------------------------------------------------------------------
class _Recorder:
    """A stdout that records what is written and when it is flushed."""

    def __init__(self) -> None:
        self.events: list[tuple[str, str]] = []

    def write(self, s: str) -> int:
        self.events.append(("write", s))
        return len(s)

    def flush(self) -> None:
        self.events.append(("flush", ""))

    def isatty(self) -> bool:
        return False


@pytest.mark.parametrize("enabled", [True, False])
def test_line_goes_to_stdout_at_once(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], enabled: bool) -> None:
    out = _Recorder()
    monkeypatch.setattr(sys, "stdout", out)
    bar = Progress("certifying", enabled=enabled)
    bar.stage("epsilon", 0.5)
    bar.line("epsilon certified <= 0.00230152")
    assert out.events == [("write", "epsilon certified <= 0.00230152\n"), ("flush", "")]  # flushed before any more work
    bar.close()
    err = capsys.readouterr().err
    assert "epsilon certified" not in err and (("certifying (epsilon)" in err) == enabled)


_LIVE = r"""
import os, pty, sys, time
pid, fd = pty.fork()
if pid == 0:
    os.environ.update(TERM="xterm", COLUMNS="120")
    from verify.cli.common import Progress
    bar = Progress("certifying")
    bar.stage("epsilon", 0.5, "84 boxes")
    time.sleep(0.3)
    bar.line("STAGE-LINE")
    bar.counter("kernel check", "leaves")(97, 97)
    bar.close()
    print("rich imported:", "rich" in sys.modules, flush=True)
    os._exit(0)
out = b""
while True:
    try:
        chunk = os.read(fd, 65536)
    except OSError:
        break
    if not chunk:
        break
    out += chunk
os.waitpid(pid, 0)
sys.stdout.write(out.decode("utf-8", "replace"))
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="a pseudo-terminal (pty.fork)")
def test_live_display_on_a_terminal_keeps_lines_whole() -> None:
    got = subprocess.run([sys.executable, "-c", _LIVE], capture_output=True, cwd=ROOT, timeout=120).stdout.decode("utf-8", "replace")
    assert "rich imported: True" in got
    assert "certifying (epsilon)" in got and "84 boxes" in got and "97/97 leaves" in got
    # the stage line is written on a line of its own: the bar was erased (cursor up, clear line) before it
    before, _, after = got.partition("STAGE-LINE")
    assert after.startswith("\r\n") and before.endswith("\x1b[2K")


def test_rich_is_not_imported_without_a_live_bar() -> None:
    code = ("import sys; from verify.cli.common import Progress, set_progress_mode; import verify.cli.app; "
            "set_progress_mode('on'); b = Progress('x'); b(0.5); b.line('l'); b.close(); print('rich' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.splitlines()[-1] == "False"


# -- the epsilon measure --------------------------------------------------------------------------
def test_ratio_progress_is_monotone_and_ends_at_one() -> None:
    rng = np.random.default_rng(0)
    for _ in range(50):
        f = RatioProgress(1.01)
        ratios = 1.0 + np.exp(rng.uniform(-6, 5, size=30))  # moves both ways
        seen = [f(k, float(r), 1.0) for k, r in enumerate(ratios)]
        assert seen[0] == 0.0 or ratios[0] <= 1.01
        assert all(0.0 <= a <= b <= 1.0 for a, b in zip(seen, seen[1:]))
        assert f(31, 1.005, 1.0) == 1.0 and f(32, 80.0, 1.0) == 1.0  # reached: stays reached
    g = RatioProgress(1.01)
    assert g(1, 0.1, 0.0) == 0.0 and g(1, math.inf, 1.0) == 0.0  # no lower bound yet: no progress
    assert g(2, 2.0, 1.0) == 0.0 and 0.0 < g(3, 1.1, 1.0) < 1.0
    steps = [g(4 + k, 1.0 + 10.0 ** -(1 + k / 4), 1.0) for k in range(5)]  # log(r - 1) evenly down
    assert np.allclose(np.diff([0.0, *steps][1:]), np.diff(steps).mean(), atol=1e-12)


# -- the kernel check's progress ----------------------------------------------------------------
def _load(name: str) -> Any:
    return load_exact((PROOFS / name).read_bytes(), name)


def _check(data: Any, jobs: int = 1, with_progress: bool = True) -> tuple[Any, list[tuple[int, int]]]:
    calls: list[tuple[int, int]] = []
    try:
        out: Any = check_certificate(data, jobs=jobs, progress=(lambda d, t: calls.append((d, t))) if with_progress else None)
    except CheckFailure as exc:
        out = ("fail", exc.link, str(exc))
    return out, calls


def _monotone_to_the_end(calls: list[tuple[int, int]]) -> None:
    assert calls, "no progress reported"
    total = calls[-1][1]
    assert all(t == total for _, t in calls)
    assert all(a <= b for (a, _), (b, _) in zip(calls, calls[1:]))
    assert calls[-1] == (total, total) and total > 0


def test_kernel_progress_changes_nothing() -> None:
    data = _load("quad1d.json")
    plain, _ = _check(data, with_progress=False)
    seen, calls = _check(data)
    assert seen == plain and plain["status"] == "verified"
    _monotone_to_the_end(calls)
    assert calls[-1][1] == plain["epsilon_leaves"] + plain["inclusion_leaves"]


def test_kernel_progress_in_worker_processes(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(pool, "PARALLEL_SECONDS", 0.0)
    monkeypatch.setattr(pool, "PARALLEL_LEAVES", 1)
    monkeypatch.setattr(pool, "SLICE_SECONDS", 1e-3)
    data = _load("quad1d.json")
    plain, _ = _check(data, with_progress=False)
    seen, calls = _check(data, jobs=2)
    assert seen == plain
    _monotone_to_the_end(calls)
    assert len(calls) > 2  # slice by slice, not all at the end


def test_kernel_verdict_on_a_failure_is_the_same_with_progress() -> None:
    data = _load("quad1d.json")
    leaf = next(i for i, t in enumerate(data["proof"]["inclusion_tree"]) if "split" not in t)
    node = data["proof"]["inclusion_tree"][leaf]
    data["proof"]["inclusion_tree"][leaf] = {k: [0 * v for v in ys] for k, ys in node.items()}  # multipliers 0
    plain, _ = _check(data, with_progress=False)
    seen, calls = _check(data)
    assert seen == plain and plain[0] == "fail" and plain[1] == "inclusion"
    assert all(d < t for d, t in calls)  # never reports completion of a check that fails


def test_a_raising_callback_does_not_change_the_verdict() -> None:
    data = _load("quad1d.json")
    plain, _ = _check(data, with_progress=False)

    def bad(done: int, total: int) -> None:
        raise ValueError("display broke")

    with pytest.warns(RuntimeWarning, match="progress callback raised ValueError: display broke"):
        out = check_certificate(data, progress=bad)
    assert out == plain


def test_inconclusive_certificate_reports_nothing() -> None:
    data = _load("quad1d.json")
    data["status"] = "inconclusive"
    out, calls = _check(data)
    assert out["status"] == "inconclusive" and calls == []


def test_error_bound_claim_progress() -> None:
    from verify.audit.claim import kernel_check_epsilon
    from verify.model import load_model
    from verify.network import load_network

    model = load_model("quad1d")
    net = load_network(model.network_path, inputs=model.network_inputs)
    data = json.loads((PROOFS / "quad1d.json").read_text())
    calls: list[tuple[int, int]] = []
    n = kernel_check_epsilon(model, net, str(data["epsilon"]), data["proof"]["epsilon_tree"],
                             progress=lambda d, t: calls.append((d, t)))
    assert n == kernel_check_epsilon(model, net, str(data["epsilon"]), data["proof"]["epsilon_tree"])
    _monotone_to_the_end(calls)
    assert calls[-1] == (n, n)
    with pytest.raises(CheckFailure):
        check_error_bound({}, progress=lambda d, t: None)


# -- training's refit and the audit -----------------------------------------------------------------
def test_refit_progress_changes_nothing() -> None:
    from verify.network.core import ReluNetwork
    from verify.training import chebyshev_refit

    rng = np.random.default_rng(1)
    net = ReluNetwork(("z1", "v"), (rng.normal(size=(6, 2)), rng.normal(size=(1, 6))), (rng.normal(size=6), rng.normal(size=1)))
    lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])

    def target(X: np.ndarray) -> np.ndarray:
        return np.sin(X[:, 0]) + X[:, 1] ** 2

    calls: list[tuple[int, int]] = []
    a = chebyshev_refit(net, target, lo, hi, samples=300, rounds=4, add_per_round=16, seed=0)
    b = chebyshev_refit(net, target, lo, hi, samples=300, rounds=4, add_per_round=16, seed=0,
                        progress=lambda d, t: calls.append((d, t)))
    assert a.to_dict() | {"seconds": 0} == b.to_dict() | {"seconds": 0}
    assert all(np.array_equal(x, y) for x, y in zip(a.network.weights, b.network.weights))
    assert calls[-1] == (b.rounds, b.rounds) and [d for d, _ in calls[:-1]] == list(range(1, b.rounds + 1))


def test_audit_stages_report_and_change_nothing() -> None:
    from verify.audit import audit_network
    from verify.model import load_model

    model = load_model("quad1d")
    seen: list[tuple[str, float]] = []
    a = audit_network(model.network_path, "quad1d")
    b = audit_network(model.network_path, "quad1d", progress=lambda s, f: seen.append((s, f)))

    def untimed(d: Any) -> Any:
        if isinstance(d, dict):
            return {k: untimed(v) for k, v in d.items() if k not in ("seconds", "timings")}
        if isinstance(d, list):
            return [untimed(v) for v in d]
        return d

    assert untimed(a.to_dict()) == untimed(b.to_dict())
    stages = list(dict.fromkeys(s for s, _ in seen))
    assert stages == ["regions", "output range", "epsilon"]
    for s in stages:
        fr = [f for t, f in seen if t == s]
        assert all(0.0 <= x <= y <= 1.0 for x, y in zip(fr, fr[1:])) and fr[-1] == 1.0, (s, fr)



def _sine(X: np.ndarray) -> np.ndarray:
    return np.sin(X[:, 0]) * X[:, 1]


@pytest.mark.parametrize("jobs", [1, pytest.param(2, marks=pytest.mark.slow)])  # 2: worker processes import torch (~20 s)
def test_training_progress_reaches_one_and_changes_nothing(jobs: int) -> None:
    from verify.network.train import TrainSettings, train_network

    settings = TrainSettings(hidden=(3,), grid_points=5, mse_steps=201, minimax_steps=0, restarts=2, eval_points=5)
    lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    seen: list[float] = []
    a = train_network(_sine, ("z1", "v"), lo, hi, settings=settings)
    b = train_network(_sine, ("z1", "v"), lo, hi, settings=settings, jobs=jobs, progress=seen.append)
    assert all(np.array_equal(x, y) for x, y in zip(a.network.weights + a.network.biases, b.network.weights + b.network.biases))
    assert seen and seen[-1] == 1.0 and all(0.0 <= x <= y <= 1.0 for x, y in zip(seen, seen[1:]))
    assert len(seen) >= 3  # steps are reported before the restarts end (every 200 steps)


def test_kernel_pool_is_really_used(monkeypatch: pytest.MonkeyPatch) -> None:
    started: list[int] = []

    class Counting(pool.ProcessPoolExecutor):  # type: ignore[name-defined, misc]
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            started.append(kwargs.get("max_workers", 0))
            super().__init__(*args, **kwargs)

    monkeypatch.setattr(pool, "ProcessPoolExecutor", Counting)
    monkeypatch.setattr(pool, "PARALLEL_SECONDS", 0.0)
    monkeypatch.setattr(pool, "PARALLEL_LEAVES", 1)
    monkeypatch.setattr(pool, "SLICE_SECONDS", 1e-3)
    _, calls = _check(_load("quad1d.json"), jobs=2)
    assert started == [2]
    _monotone_to_the_end(calls)


def test_kernel_progress_on_a_format3_certificate() -> None:
    from tests.check import test_format3

    data = load_exact(json.dumps(test_format3.certificate()), "format3")
    plain, _ = _check(data, with_progress=False)
    seen, calls = _check(data)
    assert seen == plain and plain["status"] == "verified"
    _monotone_to_the_end(calls)
    assert calls[-1][1] == plain["epsilon_leaves_total"] + plain["inclusion_leaves_total"] == 11


def test_a_callback_that_changes_flints_precision_does_not_reach_the_leaves() -> None:
    """flint's working precision is global to the process: a callback that lowers it (here to 6 bits) must
    not change what the kernel computes for the leaves after it (it rejected quad1d before the fix)."""
    from flint import ctx

    data = _load("quad1d.json")
    plain, _ = _check(data, with_progress=False)
    saved = ctx.prec

    def low(done: int, total: int) -> None:
        ctx.prec = 6

    try:
        out = check_certificate(data, progress=low)
    finally:
        ctx.prec = saved
    assert out == plain
