"""``--workers`` and ``--scheduler`` on the command line (issue 14): a running scheduler and worker
started as a user would (``dask scheduler`` / ``dask worker`` in two shells) give the shipped
certificate byte for byte; an unreachable scheduler is one line and exit 2 before any work, and
nothing is written."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("distributed")

from verify.cli import main  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory: pytest.TempPathFactory):
    d = tmp_path_factory.mktemp("dask")
    sched_file = d / "scheduler.json"
    log = (d / "log").open("w")
    sched = subprocess.Popen([str(BIN / "dask"), "scheduler", "--scheduler-file", str(sched_file), "--host", "127.0.0.1",
                              "--port", "0", "--no-dashboard"], stdout=log, stderr=log)
    procs = [sched]
    try:
        for _ in range(300):
            if sched_file.is_file() and sched_file.stat().st_size > 0:
                break
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        procs.append(subprocess.Popen([str(BIN / "dask"), "worker", address, "--nworkers", "1", "--nthreads", "1",
                                       "--no-dashboard"], stdout=log, stderr=log))
        from distributed import Client

        with Client(address, timeout=30) as c:
            c.wait_for_workers(1, timeout=60)
        yield address
    finally:
        for p in reversed(procs):  # the worker first (its nanny stops its process), then the scheduler
            p.terminate()
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:  # pragma: no cover
                p.kill()
                p.wait(timeout=10)
        log.close()


def test_running_scheduler_gives_the_shipped_certificate(scheduler, tmp_path, capsys):
    out = tmp_path / "q.json"
    assert main(["certify", "quad1d", "--gain", "paper_clf", "--scheduler", scheduler, "--out", str(out)]) == 0
    assert out.read_bytes() == (ROOT / "proofs" / "quad1d.json").read_bytes()
    assert "STATUS: VERIFIED" in capsys.readouterr().out


def test_unreachable_scheduler_is_one_line_and_exit_2(tmp_path, capsys):
    out = tmp_path / "q.json"
    t = time.perf_counter()
    assert main(["certify", "quad1d", "--scheduler", "tcp://127.0.0.1:9", "--out", str(out)]) == 2
    assert time.perf_counter() - t < 10
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--scheduler tcp://127.0.0.1:9: cannot reach the Dask scheduler" in err
    assert not out.exists()


@pytest.mark.parametrize("args, message", [
    (["--workers", "2", "--scheduler", "tcp://127.0.0.1:9"], "not allowed with argument"),
    (["--workers", "0"], "--workers"),
    (["--scheduler", "tcp://127.0.0.1"], "expected tcp://HOST:PORT"),
])
def test_bad_parallel_options(args, message, capsys):
    try:
        code = main(["certify", "quad1d", *args])
    except SystemExit as exc:  # a usage error from argparse
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err
