"""The big-M block: binaries exactly for unstable neurons, big-M values from the bounds, the
encoding reproduces the forward pass when the binaries are fixed to a point's pattern, linking of
user variables and expressions, the objective-aware reduction, and error paths."""

from __future__ import annotations

from typing import Any

import numpy as np
import pyomo.environ as pyo
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.strategies import boxes, networks
from verify.bounds import interval_bounds, lp_tightened_bounds
from verify.errors import DimensionError, InputError
from verify.encoding.bigm import FORMULATIONS, add_network_block, add_partial_block
from verify.solvers.highs import solve_model
from verify.network import ReluNetwork


def small_net(seed: int = 0, sizes: tuple[int, ...] = (2, 5, 4, 1)) -> ReluNetwork:
    rng = np.random.default_rng(seed)
    W = [rng.normal(size=(o, i)) for i, o in zip(sizes[:-1], sizes[1:])]
    b = [rng.normal(size=o) for o in sizes[1:]]
    return ReluNetwork(("z1", "z2", "z3", "z4", "v")[-sizes[0]:], tuple(W), tuple(b))


def test_binaries_only_for_unstable_neurons_and_bigm_from_bounds() -> None:
    net = small_net()
    b = lp_tightened_bounds(net, [-1, -1], [1, 1])
    m = pyo.ConcreteModel()
    nb = add_network_block(m, "net", net, b)
    unstable = {(k, j) for k, u in enumerate(b.unstable) for j in np.nonzero(u)[0]}
    assert set(nb.binaries) == unstable and nb.n_binaries == b.n_unstable
    assert all(v.is_binary() for v in nb.binaries.values())
    blk = nb.block
    assert len(blk.bigm_upper_active) == len(blk.bigm_upper_inactive) == len(unstable)
    assert len(blk.stable_active) == sum(int(a.sum()) for a in b.stable_active)
    for (k, j), z in nb.activations.items():
        if b.stable_inactive[k][j]:
            assert z.fixed and pyo.value(z) == 0.0
        elif not b.stable_active[k][j]:
            assert z.ub == pytest.approx(max(b.upper[k][j], 0.0)) and z.lb == 0.0
    # the big-M coefficients are exactly the computed bounds (no placeholders)
    coefs = []
    for con in blk.bigm_upper_inactive.values():
        from pyomo.repn import generate_standard_repn

        repn = generate_standard_repn(con.body)
        coefs += [c for v, c in zip(repn.linear_vars, repn.linear_coefs) if v.is_binary()]
    expected = sorted(-float(b.upper[k][j]) for k, j in unstable)
    assert sorted(coefs) == pytest.approx(expected, abs=0)
    assert all(abs(c) < 1e3 for c in coefs)
    for i, x in enumerate(nb.inputs):
        assert (x.lb, x.ub) == (-1.0, 1.0)
    assert (nb.output.lb, nb.output.ub) == (b.output_lower, b.output_upper)
    assert FORMULATIONS["bigm"] is add_network_block


@settings(max_examples=25)
@given(data=st.data())
def test_fixing_binaries_to_a_pattern_reproduces_the_forward_pass(data: st.DataObject) -> None:
    net = data.draw(networks())
    lo, hi = data.draw(boxes(net.n_inputs))
    b = interval_bounds(net, lo, hi)
    x = np.array([data.draw(st.floats(float(l), float(h))) for l, h in zip(lo, hi)])
    m = pyo.ConcreteModel()
    nb = add_network_block(m, "net", net, b)
    pres = net.pre_activations(x)
    for (k, j), delta in nb.binaries.items():
        delta.fix(1.0 if pres[k][0, j] > 0 else 0.0)
    for xi, v in zip(nb.inputs, x):
        xi.fix(float(v))
    m.obj = pyo.Objective(expr=nb.output)
    r = solve_model(m)
    assert r.status == "optimal"
    assert r.value == pytest.approx(float(net.forward(x)), abs=1e-7)


def test_linking_user_variables_and_expressions() -> None:
    net = small_net(1)
    b = lp_tightened_bounds(net, [-1, -1], [1, 1])
    m = pyo.ConcreteModel()
    m.z = pyo.Var(bounds=(-1, 1))
    m.y = pyo.Var()
    # network inputs (z, 0.5 z): an expression as the second input
    nb = add_network_block(m, "net", net, b, inputs=[m.z, 0.5 * m.z], output=m.y)
    m.obj = pyo.Objective(expr=m.y, sense=pyo.maximize)
    r = solve_model(m, point_vars=[m.z])
    assert r.status == "optimal"
    zs = np.linspace(-1, 1, 4001)
    ref = net.forward(np.stack([zs, 0.5 * zs], axis=1)).max()
    assert r.value is not None and r.point is not None
    assert r.value >= ref - 1e-9 and r.value <= ref + 1e-3
    assert r.value == pytest.approx(float(net.forward(np.array([r.point[0], 0.5 * r.point[0]]))), abs=1e-7)
    assert hasattr(nb.block, "link_inputs") and hasattr(nb.block, "link_output")
    # an indexed var works as well
    m2 = pyo.ConcreteModel()
    m2.x = pyo.Var(range(2))
    add_network_block(m2, "net", net, b, inputs=m2.x)
    assert len(m2.net.link_inputs) == 2


def test_objective_sense_reduction_drops_only_irrelevant_binaries() -> None:
    net = small_net(2)
    b = lp_tightened_bounds(net, [-1, -1], [1, 1])
    c = net.weights[-1][0]
    k = len(net.hidden_sizes) - 1
    for sense in ("max", "min"):
        m = pyo.ConcreteModel()
        nb = add_network_block(m, "net", net, b, objective_sense=sense)
        expect = {(k, j) for j in np.nonzero(b.unstable[k])[0] if (c[j] < 0 if sense == "max" else c[j] > 0)}
        assert nb.relaxed == expect
        assert not (set(nb.binaries) & expect)
        m.obj = pyo.Objective(expr=nb.output, sense=pyo.maximize if sense == "max" else pyo.minimize)
        m2 = pyo.ConcreteModel()
        nb2 = add_network_block(m2, "net", net, b)
        m2.obj = pyo.Objective(expr=nb2.output, sense=pyo.maximize if sense == "max" else pyo.minimize)
        r, r2 = solve_model(m), solve_model(m2)
        assert r.status == r2.status == "optimal"
        assert r.value == pytest.approx(r2.value, abs=1e-7)


def test_several_blocks_in_one_model() -> None:
    net = small_net(3)
    b = interval_bounds(net, [-1, -1], [1, 1])
    m = pyo.ConcreteModel()
    m.x = pyo.Var(range(2), bounds=(-1, 1))
    n1 = add_network_block(m, "a", net, b, inputs=m.x)
    n2 = add_network_block(m, "b", net, b, inputs=[-m.x[0], -m.x[1]])
    m.obj = pyo.Objective(expr=n1.output - n2.output, sense=pyo.maximize)
    r = solve_model(m, point_vars=[m.x[0], m.x[1]])
    assert r.status == "optimal" and r.point is not None
    x = r.point
    assert r.value == pytest.approx(float(net.forward(x) - net.forward(-x)), abs=1e-7)


def test_partial_block_targets() -> None:
    net = small_net(4)
    b = interval_bounds(net, [-1, -1], [1, 1])
    m = pyo.ConcreteModel()
    nb, targets = add_partial_block(m, "p", net, b, 1)
    assert len(targets) == net.hidden_sizes[1]
    assert all(k == 0 for k, _ in nb.activations)
    with pytest.raises(InputError, match=r"layer: expected an integer in 0..2"):
        add_partial_block(pyo.ConcreteModel(), "p", net, b, 3)
    with pytest.raises(InputError, match="name: the model already has a component 'p'"):
        add_partial_block(m, "p", net, b, 1)


def test_encoding_errors() -> None:
    net = small_net()
    b = interval_bounds(net, [-1, -1], [1, 1])
    m = pyo.ConcreteModel()
    add_network_block(m, "net", net, b)
    with pytest.raises(InputError, match="name: the model already has a component 'net'"):
        add_network_block(m, "net", net, b)
    with pytest.raises(InputError, match="name: expected a Python identifier"):
        add_network_block(m, "my net", net, b)
    with pytest.raises(DimensionError, match="bounds: expected hidden sizes"):
        add_network_block(m, "other", small_net(0, (2, 3, 1)), b)
    with pytest.raises(DimensionError, match="inputs: expected 2 Pyomo variables or expressions, found 3"):
        add_network_block(m, "n2", net, b, inputs=[m.net.output] * 3)
    with pytest.raises(InputError, match="objective_sense: expected None, 'max' or 'min'"):
        add_network_block(m, "n3", net, b, objective_sense="maximise")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="bounds: expected NeuronBounds"):
        add_network_block(m, "n4", net, {"lower": []})  # type: ignore[arg-type]
    bad: Any = "net.json"
    with pytest.raises(InputError, match="net: expected a ReluNetwork"):
        add_network_block(m, "n5", bad, b)
