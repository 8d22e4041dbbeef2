"""HiGHS wrappers: statuses read from termination conditions (infeasible is a normal outcome),
gaps passed explicitly, time limits never reported as proofs, the direct LP helper."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pyomo.environ as pyo
import pytest

from verify.errors import DimensionError, InputError
from verify.solvers.highs import SolveResult, solve_model
from verify.solvers.lp import HighsLP


def knapsack(n: int = 12, seed: int = 0) -> tuple[pyo.ConcreteModel, int]:
    rng = np.random.default_rng(seed)
    w, v = rng.integers(1, 30, size=n), rng.integers(1, 30, size=n)
    cap = int(w.sum() // 2)
    m = pyo.ConcreteModel()
    m.x = pyo.Var(range(n), within=pyo.Binary)
    m.cap = pyo.Constraint(expr=sum(int(w[i]) * m.x[i] for i in range(n)) <= cap)
    m.obj = pyo.Objective(expr=sum(int(v[i]) * m.x[i] for i in range(n)), sense=pyo.maximize)
    best = max(
        sum(int(v[i]) for i in range(n) if s >> i & 1)
        for s in range(2**n)
        if sum(int(w[i]) for i in range(n) if s >> i & 1) <= cap
    )
    return m, best


def test_milp_optimal_with_zero_gap() -> None:
    m, best = knapsack()
    r = solve_model(m, point_vars=[m.x[i] for i in range(12)])
    assert r.status == "optimal" and r.optimal
    assert r.sense == "max"
    assert r.value == pytest.approx(best, abs=1e-9)
    assert r.bound == pytest.approx(best, abs=1e-9)
    assert r.gap is not None and r.gap <= 1e-9
    assert r.point is not None and set(np.round(r.point)) <= {0.0, 1.0}
    assert r.nodes is not None and r.iterations is not None


def test_gaps_are_passed_explicitly(monkeypatch: pytest.MonkeyPatch) -> None:
    from pyomo.contrib.appsi.solvers import Highs

    seen: dict[str, Any] = {}
    real = Highs.solve

    def spy(self: Any, model: Any, *args: Any, **kw: Any) -> Any:
        seen.update(self.highs_options)
        seen["load_solution"] = self.config.load_solution
        seen["time_limit"] = self.config.time_limit
        return real(self, model, *args, **kw)

    monkeypatch.setattr(Highs, "solve", spy)
    m, _ = knapsack(6)
    solve_model(m, time_limit=30)
    assert seen["mip_rel_gap"] == 0.0 and seen["mip_abs_gap"] == 0.0
    assert seen["load_solution"] is False
    assert seen["time_limit"] == 30


def test_warmstart_and_node_limit() -> None:
    m, best = knapsack(14, seed=3)
    for v in m.x.values():
        v.set_value(0.0)  # the empty knapsack: feasible
    r = solve_model(m, warmstart=True)
    assert r.status == "optimal" and r.value == pytest.approx(best)
    r1 = solve_model(m, node_limit=1)
    assert r1.status in ("optimal", "node_limit")
    if r1.status == "node_limit" and r1.bound is not None:
        assert r1.bound >= best - 1e-9
    with pytest.raises(InputError, match="warmstart: expected True or False"):
        solve_model(m, warmstart=1)  # type: ignore[arg-type]


def test_lp_at_a_limit_has_no_bound(monkeypatch: pytest.MonkeyPatch) -> None:
    """appsi reports an LP's primal value as its bound; at a limit that is no proof: dropped."""
    from pyomo.contrib.appsi.base import TerminationCondition
    from pyomo.contrib.appsi.solvers import Highs

    real = Highs.solve

    def limited(self: Any, model: Any, *args: Any, **kw: Any) -> Any:
        res = real(self, model, *args, **kw)
        res.termination_condition = TerminationCondition.maxTimeLimit
        return res

    monkeypatch.setattr(Highs, "solve", limited)
    m = pyo.ConcreteModel()
    m.x = pyo.Var(bounds=(0, 2))
    m.obj = pyo.Objective(expr=m.x, sense=pyo.maximize)
    r = solve_model(m)
    assert r.status == "time_limit" and r.bound is None and r.value == pytest.approx(2.0)


def test_infeasible_is_an_outcome_not_an_exception() -> None:
    m = pyo.ConcreteModel()
    m.x = pyo.Var(within=pyo.Binary)
    m.y = pyo.Var(bounds=(0, 1))
    m.c = pyo.Constraint(expr=m.x + m.y >= 3)
    m.obj = pyo.Objective(expr=m.x + m.y)
    r = solve_model(m, point_vars=[m.x])
    assert r.status == "infeasible"
    assert r.value is None and r.point is None
    assert not r.optimal


def test_lp_bound_is_the_optimal_value() -> None:
    m = pyo.ConcreteModel()
    m.x = pyo.Var(bounds=(0, 2))
    m.y = pyo.Var(bounds=(0, 3))
    m.c = pyo.Constraint(expr=m.x + 2 * m.y <= 4)
    m.obj = pyo.Objective(expr=m.x + m.y, sense=pyo.maximize)
    r = solve_model(m, point_vars=[m.x, m.y])
    assert r.status == "optimal"
    assert r.value == pytest.approx(3.0) and r.bound == pytest.approx(3.0)
    assert r.point is not None
    np.testing.assert_allclose(r.point, np.array([2.0, 1.0]), atol=1e-9)


def test_unbounded() -> None:
    m = pyo.ConcreteModel()
    m.x = pyo.Var(within=pyo.Integers)
    m.y = pyo.Var()
    m.c = pyo.Constraint(expr=m.x - m.y <= 1)
    m.obj = pyo.Objective(expr=m.x + m.y, sense=pyo.maximize)
    r = solve_model(m)
    assert r.status in ("unbounded", "error")  # HiGHS may only say "infeasible or unbounded"
    assert not r.optimal


def test_time_limit_is_never_optimal() -> None:
    # a 4-32-32-1 net with interval bounds: far beyond 0.1 s
    from verify.bounds import interval_bounds
    from verify.encoding.bigm import add_network_block
    from verify.network import ReluNetwork

    rng = np.random.default_rng(0)
    sizes = [4, 32, 32, 1]
    W = [rng.normal(size=(o, i)) / np.sqrt(i) for i, o in zip(sizes[:-1], sizes[1:])]
    b = [rng.normal(size=o) / np.sqrt(i) for i, o in zip(sizes[:-1], sizes[1:])]
    net = ReluNetwork(("z1", "z2", "z3", "v"), tuple(W), tuple(b))
    bounds = interval_bounds(net, -np.ones(4), np.ones(4))
    m = pyo.ConcreteModel()
    nb = add_network_block(m, "net", net, bounds)
    m.obj = pyo.Objective(expr=nb.output, sense=pyo.maximize)
    r = solve_model(m, point_vars=nb.inputs, time_limit=0.1)
    assert r.status == "time_limit"
    assert not r.optimal
    if r.bound is not None and r.value is not None:
        assert r.bound >= r.value - 1e-9


def test_solve_result_round_trip_and_validation() -> None:
    r = SolveResult("optimal", 1.0, 1.0, np.array([0.5]), 0.1, "max", "ok", 3, 10)
    assert SolveResult.from_dict(json.loads(json.dumps(r.to_dict()))) == r
    with pytest.raises(ValueError):
        r.point[0] = 2.0  # type: ignore[index]
    with pytest.raises(InputError, match="status: expected one of"):
        SolveResult("proven", None, None, None, 0.0)  # type: ignore[arg-type]


def test_solve_model_option_errors() -> None:
    m, _ = knapsack(4)
    with pytest.raises(InputError, match="time_limit: expected a positive number"):
        solve_model(m, time_limit=-1)
    with pytest.raises(InputError, match="node_limit: expected a positive integer"):
        solve_model(m, node_limit=0)
    with pytest.raises(InputError, match="mip_rel_gap: expected a finite number >= 0"):
        solve_model(m, mip_rel_gap=-0.1)
    m.obj2 = pyo.Objective(expr=m.x[0])
    with pytest.raises(InputError, match="model: expected exactly one active objective, found 2"):
        solve_model(m)


# --- the direct LP helper ---------------------------------------------------------------------
def test_highs_lp_min_max_duals_and_column_overrides() -> None:
    A = np.array([[1.0, 2.0], [1.0, -1.0]])
    lp = HighsLP(A, np.array([-np.inf, -1.0]), np.array([4.0, 1.0]), np.zeros(2), np.full(2, 3.0))
    r = lp.solve(np.array([1.0, 1.0]), sense="max")
    assert r.status == "optimal" and r.value == pytest.approx(3.0)  # x = 2, y = 1
    assert r.x is not None
    np.testing.assert_allclose(r.x, np.array([2.0, 1.0]), atol=1e-9)
    # duals of min -x - y: col_dual = c - A'y must vanish on basic columns
    y = r.row_dual
    assert y is not None
    np.testing.assert_allclose(np.array([-1.0, -1.0]) - A.T @ y, 0.0, atol=1e-9)
    r2 = lp.solve(np.array([1.0, 1.0]), sense="min", col_lower=np.array([1.0, 0.5]), col_upper=np.full(2, 3.0))
    assert r2.value == pytest.approx(1.5)
    assert lp.solve(np.array([1.0, 1.0]), sense="min").value == pytest.approx(0.0)  # bounds restored
    r3 = lp.solve(np.array([1.0, 0.0]), col_lower=np.array([3.0, 3.0]), col_upper=np.full(2, 3.0))
    assert r3.status == "infeasible" and r3.value is None


def test_highs_lp_errors() -> None:
    with pytest.raises(DimensionError, match="row_upper: expected shape 1"):
        HighsLP(np.ones((1, 2)), np.zeros(1), np.zeros(2), np.zeros(2), np.ones(2))
    with pytest.raises(InputError, match="col_lower: contains NaN"):
        HighsLP(np.ones((1, 2)), np.zeros(1), np.zeros(1), np.array([0.0, np.nan]), np.ones(2))
    lp = HighsLP(np.ones((1, 2)), np.zeros(1), np.ones(1), np.zeros(2), np.ones(2))
    with pytest.raises(DimensionError, match="cost: expected shape 2"):
        lp.solve(np.ones(3))
    with pytest.raises(InputError, match="sense: expected 'min' or 'max'"):
        lp.solve(np.ones(2), sense="maximise")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="time_limit"):
        HighsLP(np.ones((1, 2)), np.zeros(1), np.ones(1), np.zeros(2), np.ones(2), time_limit=0)


def test_no_banner_on_stdout() -> None:
    # a fresh interpreter: the banner is printed by the first highspy.Highs of a process only
    import subprocess
    import sys

    code = (
        "import numpy as np\n"
        "from verify.solvers.lp import HighsLP, solve_lp\n"
        "from verify.solvers.qp import solve_qp\n"
        "HighsLP(np.ones((1, 1)), np.zeros(1), np.ones(1), np.zeros(1), np.ones(1)).solve(np.ones(1))\n"
        "solve_lp(np.ones(1), np.ones((1, 1)), np.zeros(1), np.ones(1), np.zeros(1), np.ones(1))\n"
        "solve_qp(np.ones((1, 1)), np.zeros(1), np.ones(1), Q=np.eye(1))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=Path(__file__).resolve().parents[2]).stdout
    assert "HiGHS" not in out


def test_pyomo_solve_prints_no_banner() -> None:
    import subprocess
    import sys

    code = (
        "import pyomo.environ as pyo\n"
        "from verify.solvers.highs import solve_model\n"
        "m = pyo.ConcreteModel(); m.x = pyo.Var(bounds=(0, 1)); m.o = pyo.Objective(expr=m.x)\n"
        "assert solve_model(m).status == 'optimal'\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=Path(__file__).resolve().parents[2]).stdout
    assert "HiGHS" not in out


def test_one_status_map() -> None:
    import highspy

    from verify.solvers.factory import model_status

    assert model_status(highspy.HighsModelStatus.kOptimal) == "optimal"
    assert model_status(highspy.HighsModelStatus.kIterationLimit) == "iteration_limit"
    assert model_status(highspy.HighsModelStatus.kNotset) == "error"
