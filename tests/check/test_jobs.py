"""``verify check --jobs N``: worker processes check the leaves of the trees, and the verdict does
not depend on N (the same summary; on a rejection the same one-line message, naming the first
failing leaf in pre-order).

The shipped certificates are checked at the default thresholds (a pool is started); the fault
and mutation tests use small certificates with the thresholds lowered so that every leaf is its own
slice of work, which puts the most slice boundaries between a failure and the leaves before it.
"""

from __future__ import annotations

import copy
import json
import os
import random
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor
from fractions import Fraction as Q
from pathlib import Path
from typing import Any

import pytest

import verify.check.pool as pool
from verify.check import CheckFailure, check_certificate, load_exact
from verify.cli.app import main

from tests.check import test_format3

ROOT = Path(__file__).resolve().parents[2]
PROOFS = ROOT / "proofs"
VERIFY = Path(sys.executable).parent / "verify"


def load(name: str) -> Any:
    return load_exact((PROOFS / name).read_bytes(), name)


def outcome(data: Any, jobs: int) -> tuple[str, Any]:
    """The kernel's verdict: ("ok", summary) or ("fail", "link: message") (or another exception)."""
    try:
        return "ok", check_certificate(data, jobs=jobs)
    except CheckFailure as exc:
        return "fail", (exc.link, str(exc))


@pytest.fixture()
def pools(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Counts the process pools started (one entry per pool)."""
    started: list[int] = []

    class Counting(ProcessPoolExecutor):
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            started.append(kwargs.get("max_workers", 0))
            super().__init__(*args, **kwargs)

    monkeypatch.setattr(pool, "ProcessPoolExecutor", Counting)
    return started


@pytest.fixture()
def tiny_slices(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every certificate is worth a pool, and every leaf is a slice of its own."""
    monkeypatch.setattr(pool, "PARALLEL_SECONDS", 0.0)
    monkeypatch.setattr(pool, "PARALLEL_LEAVES", 1)
    monkeypatch.setattr(pool, "SLICE_SECONDS", 0.0)
    monkeypatch.setattr(pool, "SLICE_MAX_SECONDS", 0.0)
    monkeypatch.setattr(pool, "SLICES_PER_WORKER", 10**9)


@pytest.fixture(scope="module")
def tight() -> Any:
    return load("quad1d_tight.json")


# ---------------------------------------------------------------- the shipped certificates ---
def test_jobs_2_gives_the_summary_of_jobs_1(tight: Any, pools: list[int]) -> None:
    one = check_certificate(tight, jobs=1)
    assert pools == []
    two = check_certificate(tight, jobs=2)
    assert pools == [2]
    assert two == one and one["status"] == "verified"
    assert one["epsilon_leaves"] == 3123 and one["inclusion_leaves"] == 5497


def test_jobs_2_on_the_direct_route(pools: list[int]) -> None:
    data = load("quad1d_direct.json")
    one = check_certificate(data, jobs=1)
    two = check_certificate(data, jobs=2)
    assert pools == [2]
    assert two == one and one["direct_leaves"] == 13384


def test_a_late_failing_leaf_is_reported_alike(tight: Any, pools: list[int]) -> None:
    """A multiplier of the last second-order leaf of the large epsilon tree made negative."""
    tree = tight["proof"]["epsilon_tree"]
    pos = max(i for i, t in enumerate(tree) if isinstance(t, dict)
              and any(len(p.get("y+", [])) > 0 for p in t["taylor"]))
    phase = next(p for p in tree[pos]["taylor"] if len(p.get("y+", [])) > 0)
    saved = phase["y+"][0]
    phase["y+"][0] = Q(-1, 1000)
    try:
        one, two = outcome(tight, 1), outcome(tight, 2)
    finally:
        phase["y+"][0] = saved
    assert pools == [2]
    assert one[0] == "fail" and one == two
    assert one[1][0] == "epsilon" and f"proof.epsilon_tree[{pos}].taylor[" in one[1][1], one


# ---------------------------------------------------------------- faults, slice by slice -----
def aircraft() -> Any:
    return json.loads((PROOFS / "aircraft_tight.json").read_text())


def exact(doc: Any) -> Any:
    return load_exact(json.dumps(doc))


def leaves_of(tree: list[Any], kind: str) -> list[int]:
    if kind == "y":
        return [i for i, t in enumerate(tree) if isinstance(t, dict) and "y" in t]
    return [i for i, t in enumerate(tree) if isinstance(t, dict) and "taylor" in t
            and any(len(p.get("y+", [])) > 0 for p in t["taylor"])]


def zero_y(tree: list[Any], i: int) -> None:
    tree[i]["y"] = ["0"] * len(tree[i]["y"])  # the bound is then 0, below the level


def negative_y_plus(tree: list[Any], i: int) -> None:
    phase = next(p for p in tree[i]["taylor"] if len(p.get("y+", [])) > 0)
    phase["y+"][0] = "-0.001"


def test_the_first_of_two_failing_leaves_is_reported(tiny_slices: None, pools: list[int]) -> None:
    doc = aircraft()
    tree = doc["proof"]["inclusion_tree"]
    ys = leaves_of(tree, "y")
    zero_y(tree, ys[-1])
    zero_y(tree, ys[len(ys) // 2])
    one, two = outcome(exact(doc), 1), outcome(exact(doc), 2)
    assert pools == [2] and one == two
    assert one[1] == ("inclusion", f"inclusion: proof.inclusion_tree[{ys[len(ys) // 2]}]: leaf bound below the level")


def test_an_epsilon_failure_comes_before_an_earlier_inclusion_failure(tiny_slices: None, pools: list[int]) -> None:
    doc = aircraft()
    eps, inc = doc["proof"]["epsilon_tree"], doc["proof"]["inclusion_tree"]
    zero_y(inc, leaves_of(inc, "y")[0])
    late = leaves_of(eps, "taylor")[-1]
    negative_y_plus(eps, late)
    one, two = outcome(exact(doc), 1), outcome(exact(doc), 2)
    assert pools == [2] and one == two
    assert one[1][0] == "epsilon" and f"proof.epsilon_tree[{late}]" in one[1][1]


def test_a_leaf_failure_comes_before_a_later_malformed_entry(tiny_slices: None, pools: list[int]) -> None:
    doc = aircraft()
    eps = doc["proof"]["epsilon_tree"]
    bad = leaves_of(eps, "taylor")[-3]
    negative_y_plus(eps, bad)
    eps[-1] = 7  # not a split dimension: the walk fails there
    one, two = outcome(exact(doc), 1), outcome(exact(doc), 2)
    assert one == two and f"proof.epsilon_tree[{bad}]" in one[1][1]
    del eps[-1]  # now the leaf fails, then the tree ends before the box is tiled
    assert outcome(exact(doc), 2) == outcome(exact(doc), 1) == one
    doc = aircraft()
    doc["proof"]["epsilon_tree"].append(-1)  # the tree's leaves hold, then an entry too many
    one, two = outcome(exact(doc), 1), outcome(exact(doc), 2)
    assert one == two == ("fail", ("epsilon", "epsilon: proof.epsilon_tree has entries after the box is tiled"))
    assert len(pools) == 3


def test_format3_failures_name_their_constraint(tiny_slices: None, pools: list[int]) -> None:
    doc = test_format3.certificate()
    assert outcome(exact(doc), 2) == outcome(exact(doc), 1) and outcome(exact(doc), 1)[0] == "ok"
    doc["constraints"][0]["proof"]["inclusion_tree"][1]["y"][0] = "0"
    doc["constraints"][1]["proof"]["epsilon_tree"][-1] = {"taylor": []}
    one, two = outcome(exact(doc), 1), outcome(exact(doc), 2)
    assert one == two and one[1][1].startswith("epsilon: constraints[1].proof.epsilon_tree[6]"), one
    assert pools


def mutate(doc: dict[str, Any], rng: random.Random) -> None:
    """One random edit of a tree of ``doc`` (a format-2 certificate, JSON values)."""
    key = rng.choice(["epsilon_tree", "inclusion_tree"])
    tree = doc["proof"][key]
    i = rng.randrange(len(tree))
    what = rng.randrange(7)
    if what == 0:
        tree[i] = -1
    elif what == 1:
        tree[i] = rng.choice([7, "x", None, [], {}, 0, 1, {"split": [0, 99]}, {"y": []}])
    elif what == 2:
        del tree[i]
    elif what == 3:
        tree.insert(i, copy.deepcopy(tree[i]))
    elif isinstance(tree[i], dict) and "y" in tree[i]:
        tree[i]["y"][rng.randrange(len(tree[i]["y"]))] = rng.choice(["0", "-1", "1e3", "abc"])
    elif isinstance(tree[i], dict) and "taylor" in tree[i]:
        phases = tree[i]["taylor"]
        p = phases[rng.randrange(len(phases))]
        if "y+" in p and p["y+"]:
            p["y+"][rng.randrange(len(p["y+"]))] = rng.choice(["0", "-1", "1e3"])
        else:
            del phases[rng.randrange(len(phases))]
    elif isinstance(tree[i], dict) and "split" in tree[i]:
        tree[i]["split"] = [0, rng.randrange(40)]
    else:
        tree[i] = {"taylor": [{"y+": [], "y-": []}]}


def test_mutated_certificates_get_the_same_verdict(tiny_slices: None, pools: list[int]) -> None:
    rng = random.Random(20261219)
    base = aircraft()
    verdicts = set()
    for _ in range(24):
        doc = copy.deepcopy(base)
        for _ in range(rng.randint(1, 2)):
            mutate(doc, rng)
        data = exact(doc)
        one = outcome(data, 1)
        assert outcome(data, 3) == one
        verdicts.add(one[0] if one[0] == "ok" else one[1][0])
    assert {"epsilon", "inclusion"} <= verdicts and len(pools) >= 12


def test_spawned_workers_give_the_same_verdicts(tiny_slices: None, pools: list[int], monkeypatch: pytest.MonkeyPatch) -> None:
    """Workers started by "spawn" (the trees pickled, the balls rebuilt at the kernel's precision)."""
    monkeypatch.setattr(pool, "START_METHOD", "spawn")
    monkeypatch.setattr(pool, "SLICES_PER_WORKER", 4)  # fewer, larger slices: spawn ships each
    monkeypatch.setattr(pool, "SLICE_SECONDS", 0.01)
    doc = aircraft()
    data = exact(doc)
    assert outcome(data, 2) == outcome(data, 1)
    inc = doc["proof"]["inclusion_tree"]
    zero_y(inc, leaves_of(inc, "y")[-1])
    negative_y_plus(doc["proof"]["epsilon_tree"], leaves_of(doc["proof"]["epsilon_tree"], "taylor")[5])
    data = exact(doc)
    one = outcome(data, 1)
    assert one[0] == "fail" and outcome(data, 2) == one
    assert len(pools) == 2


def _die(*args: Any) -> None:
    os._exit(3)  # a worker killed while checking a slice


def test_without_workers_the_check_runs_in_process(tiny_slices: None, monkeypatch: pytest.MonkeyPatch) -> None:
    data = exact(aircraft())
    one = outcome(data, 1)

    def cannot(*args: Any, **kwargs: Any) -> Any:
        raise OSError("no processes")

    real = pool.ProcessPoolExecutor
    monkeypatch.setattr(pool, "ProcessPoolExecutor", cannot)
    with pytest.warns(RuntimeWarning, match="no processes"):
        assert outcome(data, 2) == one
    monkeypatch.setattr(pool, "ProcessPoolExecutor", real)
    monkeypatch.setattr(pool, "START_METHOD", "fork")
    monkeypatch.setattr(pool, "_check", _die)
    with pytest.warns(RuntimeWarning, match="checking in process"):
        assert outcome(data, 2) == one


# ---------------------------------------------------------------- small trees, the CLI -------
def test_small_trees_start_no_pool(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError("no process pool for a small certificate")

    monkeypatch.setattr(pool, "ProcessPoolExecutor", refuse)
    data = load("aircraft_tight.json")
    assert check_certificate(data, jobs=2) == check_certificate(data, jobs=1)
    assert check_certificate(exact(test_format3.certificate()), jobs=4)["status"] == "verified"


def test_jobs_must_be_a_positive_integer() -> None:
    data = exact(test_format3.certificate())
    for bad in (0, -1, True, 1.5):
        with pytest.raises(ValueError, match="jobs"):
            check_certificate(data, jobs=bad)  # type: ignore[arg-type]


def test_cli_jobs(capsys: pytest.CaptureFixture[str]) -> None:
    out = subprocess.run([str(VERIFY), "check", str(PROOFS / "quad1d_direct.json"), "--jobs", "2", "--json"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout)
    assert res["valid"] is True and res["direct_leaves"] == 13384
    with pytest.raises(SystemExit) as exc:
        main(["check", str(PROOFS / "quad1d.json"), "--jobs", "0"])
    assert exc.value.code == 2
    assert "--jobs: expected an integer in 1..256" in capsys.readouterr().err
    assert main(["check", str(PROOFS / "quad1d.json"), "--jobs", "2"]) == 0
    assert capsys.readouterr().out.startswith("VALID: every link holds")
