"""The in-memory ReLU network and its plain numpy forward pass (the reference semantics).

A network maps its inputs (named ``z1``..``zn`` and ``v``, in the order of ``inputs``) through
affine layers with ReLU after every layer except the last, which has one output: the
approximation of ``phi_u / u_scale``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Mapping, Sequence

import numpy as np

from verify.errors import DimensionError, InputError
from verify.numeric.arrays import readonly

_INPUT_NAME = re.compile(r"^(z[1-9][0-9]*|v|v[1-9][0-9]*)$")


@dataclass(frozen=True)
class ReluNetwork:
    """A feed-forward ReLU network with one output.

    Parameters
    ----------
    inputs
        Names of the inputs, in order (``z1``..``zn``, ``v``).
    weights
        One ``out x in`` matrix per layer (row ``j`` holds the weights into neuron ``j``).
    biases
        One vector per layer.
    metadata
        Optional keys of the network file kept verbatim (``input_lower``, training settings...).
    """

    inputs: tuple[str, ...]
    weights: tuple[np.ndarray, ...]
    biases: tuple[np.ndarray, ...]
    metadata: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "inputs", tuple(self.inputs))
        object.__setattr__(self, "weights", tuple(readonly(w) for w in self.weights))
        object.__setattr__(self, "biases", tuple(readonly(b) for b in self.biases))
        object.__setattr__(self, "metadata", dict(self.metadata))
        validate_network(self)

    # -- structure -------------------------------------------------------------------------------
    @property
    def n_inputs(self) -> int:
        return len(self.inputs)

    @property
    def hidden_sizes(self) -> tuple[int, ...]:
        return tuple(w.shape[0] for w in self.weights[:-1])

    @property
    def n_hidden(self) -> int:
        return sum(self.hidden_sizes)

    @property
    def layer_sizes(self) -> tuple[int, ...]:
        return (self.n_inputs,) + tuple(w.shape[0] for w in self.weights)

    @property
    def input_box(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The ``input_lower``/``input_upper`` box stored with the network, if any."""
        lo, hi = self.metadata.get("input_lower"), self.metadata.get("input_upper")
        if lo is None or hi is None:
            return None
        return np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)

    # -- evaluation ------------------------------------------------------------------------------
    def forward(self, x: np.ndarray | Sequence[float]) -> np.ndarray:
        """Output for one point (shape ``(d,)`` -> scalar array) or many (``(N, d)`` -> ``(N,)``)."""
        X = np.asarray(x, dtype=float)
        single = X.ndim == 1
        X = np.atleast_2d(X)
        if X.shape[1] != self.n_inputs:
            raise DimensionError(
                f"network input: expected {self.n_inputs} columns ({', '.join(self.inputs)}), "
                f"found {X.shape[1]}"
            )
        h = X
        for W, b in zip(self.weights[:-1], self.biases[:-1]):
            h = np.maximum(h @ W.T + b, 0.0)
        out = (h @ self.weights[-1].T + self.biases[-1])[:, 0]
        return out[0] if single else out

    def pre_activations(self, x: np.ndarray) -> list[np.ndarray]:
        """Pre-activation values of every hidden layer, each ``(N, width)``."""
        h = np.atleast_2d(np.asarray(x, dtype=float))
        pres = []
        for W, b in zip(self.weights[:-1], self.biases[:-1]):
            z = h @ W.T + b
            pres.append(z)
            h = np.maximum(z, 0.0)
        return pres

    def pattern(self, x: np.ndarray) -> np.ndarray:
        """Activation pattern (bool, active = pre-activation > 0) of one point, all hidden layers."""
        return np.concatenate([p[0] > 0 for p in self.pre_activations(np.atleast_2d(x))])

    def forward_exact(self, x: Sequence[Fraction | int | str]) -> Fraction:
        """Exact rational forward pass: weights are taken as the exact binary value of each double."""
        h = [Fraction(xi) for xi in x]
        if len(h) != self.n_inputs:
            raise DimensionError(f"network input: expected {self.n_inputs} values, found {len(h)}")
        last = len(self.weights) - 1
        for k, (W, b) in enumerate(zip(self.weights, self.biases)):
            nxt = []
            for j in range(W.shape[0]):
                s = Fraction(float(b[j]))
                for i in range(W.shape[1]):
                    wij = float(W[j, i])
                    if wij != 0.0:
                        s += Fraction(wij) * h[i]
                nxt.append(s if k == last else max(s, Fraction(0)))
            h = nxt
        return h[0]

    # -- serialisation ---------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The network in the JSON network format (contracts section 1) as a JSON-serialisable dict.

        Returns
        -------
        dict
            Plain lists, numbers and strings (the ``--json`` form).
        """
        d: dict[str, Any] = {
            "inputs": list(self.inputs),
            "layers": [
                {"weight": W.tolist(), "bias": b.tolist()} for W, b in zip(self.weights, self.biases)
            ],
        }
        for k, v in self.metadata.items():
            if k not in ("inputs", "layers"):
                d[k] = v
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], *, source: str = "network") -> "ReluNetwork":
        """Read the JSON network format (contracts section 1).

        Parameters
        ----------
        d
            The parsed JSON object.
        source
            The file, the start of every error message.

        Returns
        -------
        ReluNetwork

        Raises
        ------
        InputError
            A missing or malformed field (one line naming it).
        """
        if not isinstance(d, Mapping):
            raise InputError(f"{source}: expected a JSON object, found {type(d).__name__}")
        for key in ("inputs", "layers"):
            if key not in d:
                raise InputError(f"{source}: missing key '{key}'")
        inputs = d["inputs"]
        if not isinstance(inputs, list) or not all(isinstance(s, str) for s in inputs):
            raise InputError(f"{source}.inputs: expected a list of names, found {inputs!r}")
        layers = d["layers"]
        if not isinstance(layers, list) or not layers:
            raise InputError(f"{source}.layers: expected a non-empty list of layers")
        weights, biases = [], []
        for k, layer in enumerate(layers):
            where = f"{source}.layers[{k}]"
            if not isinstance(layer, Mapping) or "weight" not in layer or "bias" not in layer:
                raise InputError(f"{where}: expected an object with 'weight' and 'bias'")
            weights.append(_numeric_array(layer["weight"], f"{where}.weight", ndim=2))
            biases.append(_numeric_array(layer["bias"], f"{where}.bias", ndim=1))
        meta = {k: v for k, v in d.items() if k not in ("inputs", "layers")}
        return build_network(tuple(inputs), weights, biases, meta, source=source)

    def with_layers(self, weights: Sequence[np.ndarray], biases: Sequence[np.ndarray]) -> "ReluNetwork":
        """A copy with other parameters (same inputs and metadata)."""
        return ReluNetwork(self.inputs, tuple(weights), tuple(biases), self.metadata)


def input_names(n_in: int, inputs: Sequence[str] | None, where: str) -> tuple[str, ...]:
    """The input names of a network read from a format that does not name its inputs (ONNX, torch).

    Parameters
    ----------
    n_in
        Number of inputs of the network (columns of its first weight matrix).
    inputs
        The names given by the caller (e.g. the model's network inputs), or None.
    where
        The file, the start of every error message.

    Returns
    -------
    tuple of str
        The names.

    Raises
    ------
    InputError
        If no names are given, or not ``n_in`` of them.
    """
    if inputs is None:
        raise InputError(f"{where}: this format does not name its inputs; pass the input names (e.g. the model's)")
    if len(inputs) != n_in:
        raise InputError(f"{where}: the network takes {n_in} inputs, but {len(inputs)} names were given ({', '.join(map(str, inputs))})")
    return tuple(inputs)


def build_network(inputs: Sequence[str], weights: Sequence[np.ndarray], biases: Sequence[np.ndarray],
                  metadata: Mapping[str, Any] | None = None, *, source: str) -> ReluNetwork:
    """:class:`ReluNetwork` from parts read out of a file: a validation error names ``source``
    (the file) before the field, e.g. ``net.json: network.layers[1].weight: expected 5 columns``."""
    try:
        return ReluNetwork(tuple(inputs), tuple(weights), tuple(biases), dict(metadata or {}))
    except InputError as exc:
        raise type(exc)(f"{source}: {exc}") from None


def _numeric_array(value: Any, where: str, *, ndim: int) -> np.ndarray:
    def bad() -> InputError:
        kind = "matrix (list of rows)" if ndim == 2 else "list of numbers"
        return InputError(f"{where}: expected a {kind} of finite numbers")

    if ndim == 2:
        if not isinstance(value, list) or not value or not all(isinstance(r, list) for r in value):
            raise bad()
        if len({len(r) for r in value}) != 1:
            raise DimensionError(f"{where}: rows have different lengths")
        flat = [x for r in value for x in r]
    else:
        if not isinstance(value, list) or not value:
            raise bad()
        flat = list(value)
    for x in flat:
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise bad()
        if not math.isfinite(x):
            raise InputError(f"{where}: found a non-finite value ({x})")
    return np.asarray(value, dtype=float)


def validate_network(net: ReluNetwork) -> None:
    """Check names, shapes and finiteness; raise a one-line :class:`InputError` otherwise."""
    if not net.inputs:
        raise InputError("network.inputs: expected at least one input name")
    for name in net.inputs:
        if not isinstance(name, str):
            raise InputError(f"network.inputs: expected names (strings), found {type(name).__name__} {name!r}")
        if not _INPUT_NAME.match(name):
            raise InputError(f"network.inputs: unknown input name '{name}' (expected z1..zn, v or v1..vm)")
    if len(set(net.inputs)) != len(net.inputs):
        raise InputError(f"network.inputs: duplicate names in {list(net.inputs)}")
    if len(net.weights) != len(net.biases) or not net.weights:
        raise DimensionError("network.layers: expected as many biases as weight matrices, at least one")
    fan_in = net.n_inputs
    for k, (W, b) in enumerate(zip(net.weights, net.biases)):
        where = f"network.layers[{k}]"
        if W.ndim != 2:
            raise DimensionError(f"{where}.weight: expected a matrix, found {W.ndim} dimensions")
        if W.shape[1] != fan_in:
            raise DimensionError(
                f"{where}.weight: expected {fan_in} columns (inputs to this layer), found {W.shape[1]}"
            )
        if b.shape != (W.shape[0],):
            raise DimensionError(f"{where}.bias: expected {W.shape[0]} entries, found {b.size}")
        if not (np.all(np.isfinite(W)) and np.all(np.isfinite(b))):
            raise InputError(f"{where}: weights or biases contain NaN or inf")
        fan_in = W.shape[0]
    if fan_in != 1:
        raise DimensionError(f"network.layers[{len(net.weights) - 1}]: expected 1 output, found {fan_in}")
    box = net.metadata.get("input_lower"), net.metadata.get("input_upper")
    if box[0] is not None or box[1] is not None:
        for key, val in zip(("input_lower", "input_upper"), box):
            if (
                not isinstance(val, (list, tuple))
                or len(val) != net.n_inputs
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in val)
            ):
                raise InputError(f"network.{key}: expected {net.n_inputs} finite numbers")
        if any(l > u for l, u in zip(*box)):
            raise InputError("network.input_lower: must not exceed input_upper")
