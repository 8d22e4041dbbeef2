"""Import and export of ONNX networks: a chain of Gemm (or MatMul + Add) and Relu nodes.

The ``onnx`` package parses the protobuf; onnxruntime is not needed here (the tests use it as an
independent reference). Input names come from the ``inputs`` metadata property written by
:func:`save_onnx`, or from the caller (e.g. the model's network inputs).

Files written by :func:`save_onnx` are read by onnxruntime and by OMLT's
``omlt.io.load_onnx_neural_network`` (tested in ``tests/network/test_onnx_interop.py``: the same
outputs, and the same maximum of OMLT's big-M formulation as :func:`verify.encoding.output_range`).
The reader accepts more than the writer writes (MatMul + Add, Gemm attributes left at their
defaults, ``alpha``/``beta`` other than 1).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from verify.errors import InputError, VerifyError
from verify.files.jsonio import check_input_file
from verify.network.core import ReluNetwork, build_network, input_names


def _onnx() -> Any:
    try:
        import onnx
    except ImportError:  # pragma: no cover - depends on the install
        raise InputError("reading ONNX files needs the 'onnx' package: pip install 'flatcert[onnx]'") from None
    return onnx


def network_from_onnx_model(model: Any, *, inputs: Sequence[str] | None, source: str = "onnx") -> ReluNetwork:
    """Convert a loaded ``onnx.ModelProto`` into a :class:`ReluNetwork`."""
    onnx = _onnx()
    from onnx import numpy_helper

    graph = model.graph
    inits = {t.name: numpy_helper.to_array(t).astype(float) for t in graph.initializer}
    for node in graph.node:
        if node.op_type == "Constant":
            for a in node.attribute:
                if a.name == "value":
                    inits[node.output[0]] = numpy_helper.to_array(a.t).astype(float)
    real_inputs = [i for i in graph.input if i.name not in inits]
    if len(real_inputs) != 1:
        raise InputError(f"{source}: expected one graph input, found {len(real_inputs)}")
    current = real_inputs[0].name
    weights: list[np.ndarray] = []
    biases: list[np.ndarray] = []
    pending: np.ndarray | None = None  # a MatMul waiting for its Add
    last_relu = True

    def attr(node: Any, name: str, default: Any) -> Any:
        for a in node.attribute:
            if a.name == name:
                return onnx.helper.get_attribute_value(a)
        return default

    for node in graph.node:
        if node.op_type == "Constant":
            continue
        if current not in node.input:
            raise InputError(f"{source}: node '{node.name or node.op_type}' is not on the single chain (branching graphs are not supported)")
        op = node.op_type
        if op == "Gemm":
            a_name, b_name = node.input[0], node.input[1]
            if a_name != current or b_name not in inits:
                raise InputError(f"{source}: Gemm '{node.name}' must multiply the activation by a constant")
            if attr(node, "transA", 0):
                raise InputError(f"{source}: Gemm '{node.name}' with transA=1 is not supported")
            W = inits[b_name]
            W = W if attr(node, "transB", 0) else W.T  # store out x in
            W = W * float(attr(node, "alpha", 1.0))
            c = inits[node.input[2]] if len(node.input) > 2 and node.input[2] else np.zeros(W.shape[0])
            c = np.broadcast_to(np.asarray(c).reshape(-1), (W.shape[0],)) * float(attr(node, "beta", 1.0))
            weights.append(np.asarray(W, dtype=float))
            biases.append(np.asarray(c, dtype=float))
            last_relu = False
        elif op == "MatMul":
            if node.input[0] != current or node.input[1] not in inits:
                raise InputError(f"{source}: MatMul '{node.name}' must multiply the activation by a constant")
            pending = inits[node.input[1]].T
            weights.append(np.asarray(pending, dtype=float))
            biases.append(np.zeros(pending.shape[0]))
            last_relu = False
        elif op == "Add":
            other = [n for n in node.input if n != current]
            if pending is None or len(other) != 1 or other[0] not in inits:
                raise InputError(f"{source}: Add '{node.name}' must add a constant bias after a MatMul")
            biases[-1] = biases[-1] + np.broadcast_to(inits[other[0]].reshape(-1), biases[-1].shape)
            pending = None
        elif op == "Relu":
            if last_relu or not weights:
                raise InputError(f"{source}: Relu '{node.name}' must follow a linear layer")
            pending = None
            last_relu = True
        elif op in ("Identity", "Flatten"):
            pass
        else:
            raise InputError(f"{source}: unsupported ONNX operator '{op}' (supported: Gemm, MatMul+Add, Relu)")
        current = node.output[0]
    if not weights or last_relu:
        raise InputError(f"{source}: the network must end with a linear layer")
    if graph.output and graph.output[0].name != current:
        raise InputError(f"{source}: the graph output is not the end of the Gemm/Relu chain")
    if inputs is None:
        meta = {p.key: p.value for p in model.metadata_props}
        if "inputs" in meta:
            inputs = [s.strip() for s in meta["inputs"].split(",")]
    names = input_names(weights[0].shape[1], inputs, source)
    return build_network(names, weights, biases, source=source)


def load_onnx(path: Path, *, inputs: Sequence[str] | None) -> ReluNetwork:
    """Read an ``.onnx`` file."""
    onnx = _onnx()
    check_input_file(path, what="ONNX file")
    try:
        model = onnx.load(str(path))
    except Exception as exc:  # noqa: BLE001 - any unreadable file is bad input
        raise InputError(f"{path}: not a readable ONNX file ({type(exc).__name__})") from None
    try:
        return network_from_onnx_model(model, inputs=inputs, source=str(path))
    except VerifyError:
        raise
    except (ValueError, TypeError, KeyError, IndexError, AttributeError) as exc:
        # a graph that parses but is not the Gemm/Relu chain in some way the checks above miss
        # (a missing initializer, a string tensor, shapes that do not broadcast)
        raise InputError(f"{path}: not a supported ONNX network ({type(exc).__name__}: "
                         f"{str(exc).splitlines()[0] if str(exc) else 'malformed graph'})") from None


#: The ONNX operator set and IR version :func:`save_onnx` writes (Gemm-13 and Relu-13 in double
#: precision; read by onnxruntime >= 1.17 and by OMLT's ``load_onnx_neural_network``).
ONNX_OPSET = 13
ONNX_IR_VERSION = 8


def save_onnx(net: ReluNetwork, path: str | Path) -> None:
    """Write the network as an ONNX graph of Gemm and Relu nodes in float64.

    The graph is the one other tools expect of a dense ReLU network: one input ``input`` of shape
    ``[batch, n_inputs]`` (a symbolic batch dimension), one output ``output`` of shape
    ``[batch, 1]``, the weights and biases as initialisers (not graph inputs), and every Gemm
    with all four attributes spelled out (``alpha = beta = 1``, ``transA = 0``, ``transB = 1``:
    the weight initialiser is stored out x in, as in the JSON format). OMLT's reader requires the
    explicit attributes (it reads ``alpha`` and ``beta`` without defaults). The input names go
    into the ``inputs`` metadata property, read back by :func:`load_onnx`.

    Parameters
    ----------
    net : ReluNetwork
        The network to write.
    path : str or Path
        The ``.onnx`` file (replaced).

    Raises
    ------
    InputError
        When the ``onnx`` package is not installed.
    """
    onnx = _onnx()
    from onnx import TensorProto, helper, numpy_helper

    nodes, inits = [], []
    cur = "input"
    last = len(net.weights) - 1
    for k, (W, b) in enumerate(zip(net.weights, net.biases)):
        inits.append(numpy_helper.from_array(np.array(W, dtype=np.float64), f"W{k}"))
        inits.append(numpy_helper.from_array(np.array(b, dtype=np.float64), f"b{k}"))
        out = "output" if k == last else f"h{k}"
        nodes.append(helper.make_node("Gemm", [cur, f"W{k}", f"b{k}"], [out], name=f"gemm{k}",
                                      alpha=1.0, beta=1.0, transA=0, transB=1))
        cur = out
        if k < last:
            nodes.append(helper.make_node("Relu", [cur], [f"r{k}"], name=f"relu{k}"))
            cur = f"r{k}"
    graph = helper.make_graph(
        nodes,
        "relu_network",
        [helper.make_tensor_value_info("input", TensorProto.DOUBLE, ["batch", net.n_inputs])],
        [helper.make_tensor_value_info(cur, TensorProto.DOUBLE, ["batch", 1])],
        initializer=inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", ONNX_OPSET)],
                              producer_name="flatcert")
    model.ir_version = ONNX_IR_VERSION
    helper.set_model_props(model, {"inputs": ",".join(net.inputs)})
    onnx.checker.check_model(model, full_check=True)
    onnx.save(model, str(path))
