"""ONNX files written by :func:`verify.network.onnx_io.save_onnx` read by the tools users have.

* onnxruntime (the ONNX reference runtime) evaluates the file to ReluNetwork's forward pass;
* OMLT 1.2.2 (``omlt.io.load_onnx_neural_network``, an independent reader and big-M formulation
  of ReLU networks) loads it, and the maximum and minimum of its ``ReluBigMFormulation`` over a
  box, solved by HiGHS with a zero gap, equal :func:`verify.encoding.output_range`'s;
* our own reader still reads the files written before the Gemm attributes were spelled out.

Networks: the shipped Quad1D network and random networks with two hidden layers (weights in
quarters, exact in binary).
"""

from __future__ import annotations

from itertools import pairwise
from pathlib import Path

import numpy as np
import pytest

from verify.network import ReluNetwork, load_network
from verify.network.onnx_io import ONNX_OPSET, save_onnx

onnx = pytest.importorskip("onnx")

ROOT = Path(__file__).resolve().parent.parent.parent
QUAD1D = ROOT / "models" / "quad1d" / "network.json"
QUAD1D_BOX = (np.array([-3.2, -2.3, -1.6]), np.array([3.2, 2.3, 1.6]))  # models/quad1d/model.toml


def random_network(seed: int, widths: tuple[int, ...] = (3, 6, 5, 1)) -> ReluNetwork:
    """A network of the given layer widths (two hidden layers by default), weights and biases in
    quarters in [-2, 2] (exact in binary)."""
    rng = np.random.default_rng(seed)
    weights = [rng.integers(-8, 9, size=(o, i)) / 4 for i, o in pairwise(widths)]
    biases = [rng.integers(-4, 5, size=o) / 4 for o in widths[1:]]
    names = ("z1", "z2", "z3", "z4", "z5")[: widths[0] - 1] + ("v",)
    return ReluNetwork(inputs=names, weights=tuple(weights), biases=tuple(biases))


def networks() -> list[tuple[str, ReluNetwork, tuple[np.ndarray, np.ndarray]]]:
    box3 = (np.array([-1.0, -2.0, -0.5]), np.array([1.5, 1.0, 2.0]))
    return [("quad1d", load_network(QUAD1D), QUAD1D_BOX),
            ("random0", random_network(0), box3),
            ("random7", random_network(7, (2, 8, 4, 1)), (np.array([-2.0, -1.0]), np.array([1.0, 3.0])))]


@pytest.fixture(scope="module", params=[n[0] for n in networks()])
def saved(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
          ) -> tuple[ReluNetwork, Path, tuple[np.ndarray, np.ndarray]]:
    name, net, box = next(n for n in networks() if n[0] == request.param)
    path = tmp_path_factory.mktemp("onnx") / f"{name}.onnx"
    save_onnx(net, path)
    return net, path, box


def test_the_graph_is_what_other_readers_expect(saved: tuple[ReluNetwork, Path, tuple[np.ndarray, np.ndarray]]) -> None:
    net, path, _ = saved
    model = onnx.load(str(path))
    onnx.checker.check_model(model, full_check=True)
    assert [o.version for o in model.opset_import if o.domain in ("", "ai.onnx")] == [ONNX_OPSET]
    g = model.graph
    assert [i.name for i in g.input] == ["input"]  # the initialisers are not graph inputs
    assert [o.name for o in g.output] == ["output"]
    dims = [[d.dim_param or d.dim_value for d in t.type.tensor_type.shape.dim] for t in (g.input[0], g.output[0])]
    assert dims == [["batch", net.n_inputs], ["batch", 1]]
    gemms = [n for n in g.node if n.op_type == "Gemm"]
    assert len(gemms) == len(net.weights)
    assert [n.op_type for n in g.node] == ["Gemm", "Relu"] * (len(net.weights) - 1) + ["Gemm"]
    for node in gemms:
        attrs = {a.name: onnx.helper.get_attribute_value(a) for a in node.attribute}
        assert attrs == {"alpha": 1.0, "beta": 1.0, "transA": 0, "transB": 1}, node.name
        assert len(node.input) == 3  # OMLT needs the bias input
    assert {p.key: p.value for p in model.metadata_props}["inputs"] == ",".join(net.inputs)
    back = load_network(path)
    X = np.random.default_rng(1).uniform(-3, 3, size=(64, net.n_inputs))
    assert back.inputs == net.inputs and np.array_equal(back.forward(X), net.forward(X))


def test_onnxruntime_evaluates_the_forward_pass(saved: tuple[ReluNetwork, Path, tuple[np.ndarray, np.ndarray]]) -> None:
    ort = pytest.importorskip("onnxruntime")
    net, path, (lo, hi) = saved
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    assert [i.name for i in sess.get_inputs()] == ["input"] and [o.name for o in sess.get_outputs()] == ["output"]
    X = np.random.default_rng(2).uniform(lo - 1.0, hi + 1.0, size=(500, net.n_inputs))
    ref = sess.run(None, {"input": X})[0]
    assert ref.shape == (500, 1) and ref.dtype == np.float64
    np.testing.assert_allclose(ref[:, 0], net.forward(X), rtol=1e-12, atol=1e-12)
    one = sess.run(None, {"input": X[:1]})[0]  # a batch of one
    np.testing.assert_allclose(one[:, 0], net.forward(X[:1]), rtol=1e-12, atol=1e-12)


def _omlt_extreme(net: ReluNetwork, path: Path, lo: np.ndarray, hi: np.ndarray, sense: str) -> float:
    """The optimum of OMLT's big-M formulation of the file over the box, by HiGHS with a zero gap
    (termination checked before the value is used)."""
    pytest.importorskip("omlt")
    import pyomo.environ as pyo
    from omlt import OmltBlock
    from omlt.io import load_onnx_neural_network
    from omlt.neuralnet import ReluBigMFormulation
    from pyomo.contrib.solver.common.factory import SolverFactory
    from pyomo.contrib.solver.common.results import TerminationCondition

    definition = load_onnx_neural_network(onnx.load(str(path)),
                                          input_bounds={i: (float(lo[i]), float(hi[i])) for i in range(len(lo))})
    m = pyo.ConcreteModel()
    m.nn = OmltBlock()
    m.nn.build_formulation(ReluBigMFormulation(definition))
    assert list(m.nn.inputs.keys()) == list(range(len(lo))) and list(m.nn.outputs.keys()) == [0]
    m.obj = pyo.Objective(expr=m.nn.outputs[0], sense=pyo.maximize if sense == "max" else pyo.minimize)
    opt = SolverFactory("highs")
    if not opt.available():
        pytest.skip("HiGHS is not available to Pyomo")
    res = opt.solve(m, solver_options={"mip_rel_gap": 0.0, "mip_abs_gap": 0.0})
    assert res.termination_condition == TerminationCondition.convergenceCriteriaSatisfied, res.termination_condition
    value = float(res.incumbent_objective)
    # the optimum is attained at OMLT's own input point: re-evaluate it with our forward pass
    x = np.array([pyo.value(m.nn.inputs[i]) for i in range(len(lo))])
    assert np.all(x >= lo - 1e-9) and np.all(x <= hi + 1e-9)
    assert float(net.forward(np.clip(x, lo, hi))) == pytest.approx(value, rel=1e-7, abs=1e-7)
    return value


def test_omlt_reads_the_file_and_its_bigm_range_matches_ours(
        saved: tuple[ReluNetwork, Path, tuple[np.ndarray, np.ndarray]]) -> None:
    from verify.encoding import output_range

    net, path, (lo, hi) = saved
    ours = output_range(net, lo, hi)
    assert ours.status == "optimal"
    for sense, res in (("max", ours.maximum), ("min", ours.minimum)):
        theirs = _omlt_extreme(net, path, lo, hi, sense)
        assert theirs == pytest.approx(res.value, rel=1e-7, abs=1e-9), (sense, theirs, res.value)
        # and both lie within our proven bound (max <= bound, min >= bound), up to the MILP tolerance
        assert res.bound is not None
        assert (theirs <= res.bound + 1e-7) if sense == "max" else (theirs >= res.bound - 1e-7)


def test_files_written_before_the_explicit_attributes_still_load(tmp_path: Path) -> None:
    """The earlier ``save_onnx`` wrote Gemm with ``transB`` only, output ``h<k>`` and an unnamed
    batch dimension: our reader reads it to the same network (its defaults alpha = beta = 1)."""
    from onnx import TensorProto, helper, numpy_helper

    net = random_network(3)
    nodes, inits, cur = [], [], "input"
    for k, (W, b) in enumerate(zip(net.weights, net.biases)):
        inits += [numpy_helper.from_array(np.array(W), f"W{k}"), numpy_helper.from_array(np.array(b), f"b{k}")]
        nodes.append(helper.make_node("Gemm", [cur, f"W{k}", f"b{k}"], [f"h{k}"], transB=1, name=f"gemm{k}"))
        cur = f"h{k}"
        if k < len(net.weights) - 1:
            nodes.append(helper.make_node("Relu", [cur], [f"r{k}"], name=f"relu{k}"))
            cur = f"r{k}"
    graph = helper.make_graph(nodes, "relu_network",
                              [helper.make_tensor_value_info("input", TensorProto.DOUBLE, [None, net.n_inputs])],
                              [helper.make_tensor_value_info(cur, TensorProto.DOUBLE, [None, 1])], initializer=inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    helper.set_model_props(model, {"inputs": ",".join(net.inputs)})
    old = tmp_path / "old.onnx"
    onnx.save(model, str(old))
    new = tmp_path / "new.onnx"
    save_onnx(net, new)
    got_old, got_new = load_network(old), load_network(new)
    assert got_old.inputs == got_new.inputs == net.inputs
    for x, y, z in zip(got_old.weights + got_old.biases, got_new.weights + got_new.biases, net.weights + net.biases):
        assert np.array_equal(x, y) and np.array_equal(y, z)
