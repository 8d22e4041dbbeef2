"""Network format: validation errors, JSON/ONNX/torch round trips against independent references."""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.strategies import networks
from verify.errors import DimensionError, InputError
from verify.network import ReluNetwork, load_network, save_network

GOOD = {
    "inputs": ["z2", "z3", "v"],
    "layers": [
        {"weight": [[1.0, -0.5, 0.25], [0.0, 2.0, -1.0]], "bias": [0.1, -0.2]},
        {"weight": [[0.5, -1.5]], "bias": [0.05]},
    ],
}


def write(tmp_path: Path, data: object, name: str = "net.json") -> Path:
    p = tmp_path / name
    p.write_text(json.dumps(data) if not isinstance(data, str) else data)
    return p


def test_forward_matches_hand_computation() -> None:
    net = ReluNetwork.from_dict(GOOD)
    x = np.array([1.0, 2.0, -1.0])
    h = np.maximum(np.array([1.0 - 1.0 - 0.25 + 0.1, 0.0 + 4.0 + 1.0 - 0.2]), 0)
    assert net.forward(x) == pytest.approx(0.5 * h[0] - 1.5 * h[1] + 0.05)
    assert net.forward(np.stack([x, x])).shape == (2,)
    exact = net.forward_exact([1, 2, -1])
    assert isinstance(exact, Fraction)
    assert abs(float(exact) - net.forward(x)) < 1e-12


def test_arrays_are_read_only() -> None:
    net = ReluNetwork.from_dict(GOOD)
    with pytest.raises(ValueError):
        net.weights[0][0, 0] = 3.0


@pytest.mark.parametrize(
    "mutate, match",
    [
        (lambda d: d.pop("inputs"), "missing key 'inputs'"),
        (lambda d: d.__setitem__("inputs", ["z2", "w", "v"]), "unknown input name 'w'"),
        (lambda d: d.__setitem__("inputs", ["z2", "z2", "v"]), "duplicate"),
        (lambda d: d["layers"][0].__setitem__("bias", [0.1]), r"layers\[0\]\.bias: expected 2 entries"),
        (lambda d: d["layers"][0]["weight"][0].__setitem__(1, float("nan")), "non-finite"),
        (lambda d: d["layers"][0]["weight"][0].__setitem__(1, "x"), r"layers\[0\]\.weight: expected a matrix"),
        (lambda d: d["layers"][1].__setitem__("weight", [[1.0, 2.0, 3.0]]), r"layers\[1\]\.weight: expected 2 columns"),
        (lambda d: d["layers"][0].__setitem__("weight", [[1.0, 2.0], [3.0, 4.0]]), r"layers\[0\]\.weight: expected 3 columns"),
        (lambda d: d["layers"][1].__setitem__("weight", [[1.0, 2.0], [1.0, 1.0]]) or d["layers"][1].__setitem__("bias", [0, 0]), "expected 1 output"),
        (lambda d: d.__setitem__("input_lower", [0, 0]) or d.__setitem__("input_upper", [1, 1, 1]), "input_lower: expected 3"),
    ],
)
def test_bad_network_json(tmp_path: Path, mutate, match: str) -> None:  # type: ignore[no-untyped-def]
    d = json.loads(json.dumps(GOOD))
    mutate(d)
    with pytest.raises(InputError, match=match):
        load_network(write(tmp_path, d))


def test_not_json_and_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not valid JSON"):
        load_network(write(tmp_path, "{not json"))
    with pytest.raises(InputError, match="no such network file"):
        load_network(tmp_path / "missing.json")


def test_nan_literal_rejected(tmp_path: Path) -> None:
    text = json.dumps(GOOD).replace("0.25", "NaN")
    with pytest.raises(InputError, match="non-finite"):
        load_network(write(tmp_path, text))


def test_forward_wrong_width() -> None:
    net = ReluNetwork.from_dict(GOOD)
    with pytest.raises(DimensionError, match="expected 3 columns"):
        net.forward(np.zeros((2, 4)))


@settings(max_examples=25)
@given(net=networks(), seed=st.integers(0, 2**16))
def test_json_round_trip(tmp_path_factory: pytest.TempPathFactory, net: ReluNetwork, seed: int) -> None:
    p = tmp_path_factory.mktemp("rt") / "n.json"
    save_network(net, p)
    back = load_network(p)
    X = np.random.default_rng(seed).uniform(-3, 3, size=(50, net.n_inputs))
    assert back.inputs == net.inputs
    assert np.array_equal(back.forward(X), net.forward(X))


@settings(max_examples=15)
@given(net=networks(), seed=st.integers(0, 2**16))
def test_onnx_round_trip_and_onnxruntime(tmp_path_factory: pytest.TempPathFactory, net: ReluNetwork, seed: int) -> None:
    ort = pytest.importorskip("onnxruntime")
    from verify.network.onnx_io import save_onnx

    p = tmp_path_factory.mktemp("onnx") / "n.onnx"
    save_onnx(net, p)
    back = load_network(p)
    X = np.random.default_rng(seed).uniform(-3, 3, size=(40, net.n_inputs))
    assert back.inputs == net.inputs
    assert np.array_equal(back.forward(X), net.forward(X))
    sess = ort.InferenceSession(str(p), providers=["CPUExecutionProvider"])
    ref = sess.run(None, {"input": X})[0][:, 0]
    np.testing.assert_allclose(ref, net.forward(X), rtol=1e-12, atol=1e-12)


@settings(max_examples=15)
@given(net=networks(), seed=st.integers(0, 2**16))
def test_torch_round_trip(tmp_path_factory: pytest.TempPathFactory, net: ReluNetwork, seed: int) -> None:
    torch = pytest.importorskip("torch")
    from verify.network.torch_io import network_to_torch, save_torch

    d = tmp_path_factory.mktemp("pt")
    save_torch(net, d / "n.pt")
    back = load_network(d / "n.pt")
    X = np.random.default_rng(seed).uniform(-3, 3, size=(40, net.n_inputs))
    assert np.array_equal(back.forward(X), net.forward(X))
    ref = network_to_torch(net)(torch.from_numpy(X)).detach().numpy()[:, 0]
    np.testing.assert_allclose(ref, net.forward(X), rtol=1e-12, atol=1e-12)
    # a pickled Sequential with names supplied by the caller: refused unless the caller trusts it
    torch.save(network_to_torch(net), d / "seq.pt")
    with pytest.raises(InputError, match="runs code from the file: pass --allow-pickle"):
        load_network(d / "seq.pt", inputs=net.inputs)
    seq = load_network(d / "seq.pt", inputs=net.inputs, allow_pickle=True)
    assert np.array_equal(seq.forward(X), net.forward(X))


def test_onnx_matmul_add_and_unsupported(tmp_path: Path) -> None:
    onnx = pytest.importorskip("onnx")
    from onnx import TensorProto, helper, numpy_helper

    W = np.array([[1.0, 2.0], [-1.0, 0.5], [0.0, 1.0]])  # in x out for MatMul
    b = np.array([0.1, 0.2])
    W2 = np.array([[1.0], [-1.0]])

    def build(op: str) -> Path:
        nodes = [
            helper.make_node("MatMul", ["x", "W"], ["m"]),
            helper.make_node("Add", ["m", "b"], ["a"]),
            helper.make_node(op, ["a"], ["r"]),
            helper.make_node("MatMul", ["r", "W2"], ["y"]),
        ]
        g = helper.make_graph(
            nodes, "g",
            [helper.make_tensor_value_info("x", TensorProto.DOUBLE, [None, 3])],
            [helper.make_tensor_value_info("y", TensorProto.DOUBLE, [None, 1])],
            initializer=[numpy_helper.from_array(W, "W"), numpy_helper.from_array(b, "b"),
                         numpy_helper.from_array(W2, "W2")],
        )
        m = helper.make_model(g, opset_imports=[helper.make_opsetid("", 13)])
        p = tmp_path / f"{op}.onnx"
        onnx.save(m, str(p))
        return p

    net = load_network(build("Relu"), inputs=["z2", "z3", "v"])
    x = np.array([0.5, -1.0, 2.0])
    assert net.forward(x) == pytest.approx(float((np.maximum(x @ W + b, 0) @ W2)[0]))
    with pytest.raises(InputError, match="unsupported ONNX operator 'Sigmoid'"):
        load_network(build("Sigmoid"), inputs=["z2", "z3", "v"])
    with pytest.raises(InputError, match="does not name its inputs"):
        load_network(build("Relu"))


def test_torch_unsupported_layer(tmp_path: Path) -> None:
    torch = pytest.importorskip("torch")
    seq = torch.nn.Sequential(torch.nn.Linear(2, 3), torch.nn.Tanh(), torch.nn.Linear(3, 1))
    torch.save(seq, tmp_path / "bad.pt")
    with pytest.raises(InputError, match="unsupported layer 1 \\(Tanh\\)"):
        load_network(tmp_path / "bad.pt", inputs=["z1", "v"], allow_pickle=True)


def test_training_keeps_freed_buffers_on_linux() -> None:
    """The training's malloc setting (a 1.6x speed-up measured in BENCHMARKS) is applied where glibc is."""
    import sys

    from verify.network.train import retain_freed_memory

    applied = retain_freed_memory()
    if sys.platform.startswith("linux"):
        import ctypes.util

        if ctypes.util.find_library("c") and "musl" not in (ctypes.util.find_library("c") or ""):
            assert applied
    else:
        assert not applied
