"""The SCIP cross-check of the level (optional: skipped without pyscipopt).

It agrees with the per-region QPs on random problems (network- and face-active) and on the shipped
Quad1D network; its level is the dual bound minus the margin, so it never exceeds the primal; a
time limit is a SolverError, and a missing pyscipopt an ImportError that says how to install it."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from tests.level.test_level import random_problem
from verify.errors import InputError, SolverError
from verify.level import LevelProblem, level_qp

pytest.importorskip("pyscipopt")

from verify.level.scip import level_scip, scip_available

ROOT = Path(__file__).resolve().parents[2]
#: SCIP's objective may sit about 1e-8 below the true minimum (STACK_NOTES.md).
AGREE_RTOL = 1e-7


def _check(pb: LevelProblem) -> None:
    ref, res = level_qp(pb), level_scip(pb)
    assert all(s["status"] in ("optimal", "infeasible") for s in res.stats["solves"])
    assert res.method == "scip"
    assert res.level == pytest.approx(ref.level, rel=AGREE_RTOL)
    assert res.stats["primal_level"] == pytest.approx(ref.level, rel=AGREE_RTOL)
    assert res.level <= res.stats["primal_level"]  # the dual bound, backed off
    assert res.level <= ref.level * (1 + 1e-12)  # the safe side of the exact QP answer


def test_available() -> None:
    assert scip_available()


# network-active (2, 16, 29: one and two hidden layers) and face-active (0, 3) random problems
@pytest.mark.parametrize("seed", [2, 16, 29, 0, 3])
def test_agrees_with_qp_on_random_problems(seed: int) -> None:
    _check(random_problem(seed, depth=1 + seed % 2))


def test_agrees_with_qp_on_quad1d() -> None:
    from verify.gains import load_gain
    from verify.model import load_model
    from verify.network import load_network

    model = load_model("quad1d")
    assert model.folder is not None and model.folder.resolve() == (ROOT / "models" / "quad1d").resolve()
    net = load_network(model.folder / "network.json", inputs=model.network_inputs)
    gain = load_gain(model.folder, "paper_clf", model.A, model.B)
    lo, hi = model.workspace
    pb = LevelProblem(network=net, lower=lo, upper=hi, A=model.A, B=model.B, K=gain.K, P=gain.P,
                      kappa=gain.kappa, epsilon=0.0023, u_bar=model.u_bar, u_scale=model.u_scale)
    _check(pb)
    assert level_scip(pb).active["kind"] == "network"  # the default workspace leaves the network binding


def test_time_limit_is_a_solver_error() -> None:
    with pytest.raises(SolverError, match="not proven"):
        level_scip(random_problem(2), time_limit=1e-9)


def test_bad_time_limit() -> None:
    with pytest.raises(InputError, match="time_limit"):
        level_scip(random_problem(2), time_limit=-1.0)


def test_missing_pyscipopt(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "pyscipopt", None)  # makes `import pyscipopt` raise ImportError
    with pytest.raises(ImportError, match="pip install"):
        level_scip(random_problem(2))
    assert not scip_available()
