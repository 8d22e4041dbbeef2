"""verify.NetworkBlock (issue 15): the big-M encoding as a Pyomo block in a user's own model. Its
maximum over the box equals the exact output range's and bounds every sampled value; a user's
constraints on its inputs work; the bounds are exposed; bad arguments are one-line errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pyo = pytest.importorskip("pyomo.environ")

import verify  # noqa: E402
from verify.encoding import output_range  # noqa: E402
from verify.errors import DimensionError, InputError  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
LOWER, UPPER = [-3.2, -2.3, -1.6], [3.2, 2.3, 1.6]


@pytest.fixture(scope="module")
def net() -> verify.ReluNetwork:
    return verify.load_network(ROOT / "models" / "quad1d" / "network.json")


def _solve(m: object) -> None:
    res = pyo.SolverFactory("appsi_highs").solve(m)
    assert str(res.solver.termination_condition) == "optimal"


@pytest.mark.parametrize("bounds", ["interval", "lp"])
def test_maximum_over_the_box_matches_output_range_and_samples(net: verify.ReluNetwork, bounds: str) -> None:
    m = pyo.ConcreteModel()
    m.net = verify.NetworkBlock(net, lower=LOWER, upper=UPPER, formulation="bigm", bounds=bounds)
    assert isinstance(m.net, verify.NetworkBlock)
    assert m.net.formulation == "bigm" and m.net.bounds_method == bounds
    assert list(m.net.inputs.index_set()) == list(range(net.n_inputs))
    for i in range(net.n_inputs):
        assert m.net.inputs[i].bounds == (LOWER[i], UPPER[i])
    nb = m.net.neuron_bounds
    assert nb.method == bounds
    assert m.net.output.bounds == m.net.output_bounds == (nb.output_lower, nb.output_upper)
    assert set(m.net.binaries) == {(k, j) for k in range(len(net.hidden_sizes)) for j in range(net.hidden_sizes[k])
                                   if nb.unstable[k][j]}
    m.obj = pyo.Objective(expr=m.net.output, sense=pyo.maximize)
    _solve(m)
    top = pyo.value(m.net.output)
    rng = output_range(net, LOWER, UPPER)
    assert top == pytest.approx(rng.upper, rel=1e-7, abs=1e-9)
    x = np.array([pyo.value(m.net.inputs[i]) for i in range(net.n_inputs)])
    assert float(net.forward(x)) == pytest.approx(top, abs=1e-7)  # the optimum is the network's value
    grid = np.stack(np.meshgrid(*[np.linspace(lo, hi, 21) for lo, hi in zip(LOWER, UPPER)]), -1).reshape(-1, 3)
    sampled = float(np.max(net.forward(grid)))
    assert top + 1e-9 >= sampled  # one-sided: the MILP maximum bounds every sample
    assert nb.output_upper + 1e-12 >= top


def test_a_users_constraint_on_the_inputs(net: verify.ReluNetwork) -> None:
    m = pyo.ConcreteModel()
    m.net = verify.NetworkBlock(net, lower=LOWER, upper=UPPER)
    m.fix_x0 = pyo.Constraint(expr=m.net.inputs[0] == 0.5)
    m.obj = pyo.Objective(expr=m.net.output, sense=pyo.minimize)
    _solve(m)
    x = np.array([pyo.value(m.net.inputs[i]) for i in range(net.n_inputs)])
    assert x[0] == pytest.approx(0.5, abs=1e-9)
    assert pyo.value(m.net.output) == pytest.approx(float(net.forward(x)), abs=1e-7)
    # the minimum with x0 fixed is at least the unconstrained minimum over the box
    assert pyo.value(m.net.output) + 1e-9 >= output_range(net, LOWER, UPPER).lower


def test_two_blocks_in_one_model_and_the_default_box(net: verify.ReluNetwork) -> None:
    m = pyo.ConcreteModel()
    m.a = verify.NetworkBlock(net)  # the network's recorded input_lower / input_upper
    m.b = verify.NetworkBlock(net, lower=LOWER, upper=UPPER)
    assert list(m.a.input_lower) == list(net.input_box[0])
    m.same = pyo.Constraint(range(3), rule=lambda mm, i: mm.a.inputs[i] == mm.b.inputs[i])
    m.obj = pyo.Objective(expr=m.a.output - m.b.output, sense=pyo.maximize)
    _solve(m)
    assert abs(pyo.value(m.obj)) <= 1e-7  # the same network at the same point


def test_bad_arguments(net: verify.ReluNetwork) -> None:
    with pytest.raises(InputError, match=r"formulation: unknown formulation 'bigm-objective' \(choices: bigm\)"):
        verify.NetworkBlock(net, lower=LOWER, upper=UPPER, formulation="bigm-objective")
    with pytest.raises(InputError, match=r"bounds: unknown neuron bounds 'milp' \(choices: interval, lp\)"):
        verify.NetworkBlock(net, lower=LOWER, upper=UPPER, bounds="milp")
    with pytest.raises(DimensionError, match="lower: expected 3 numbers"):
        verify.NetworkBlock(net, lower=[0, 0], upper=UPPER)
    with pytest.raises(InputError, match=r"lower\[1\] = 3.0 exceeds upper\[1\]"):
        verify.NetworkBlock(net, lower=[0, 3, 0], upper=UPPER)
    with pytest.raises(InputError, match="upper: expected finite numbers"):
        verify.NetworkBlock(net, lower=LOWER, upper=[1, float("inf"), 1])
    with pytest.raises(InputError, match="net: expected a ReluNetwork"):
        verify.NetworkBlock("network.json", lower=LOWER, upper=UPPER)
