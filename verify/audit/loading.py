"""Loading the audited network (JSON, ONNX or torch) and checking that its inputs are the
model's network inputs (names, order, count)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from verify.errors import InputError

if TYPE_CHECKING:  # pragma: no cover
    from verify.model import FlatModel
    from verify.network import ReluNetwork

#: Network file formats by suffix; any other suffix is read as JSON.
NETWORK_FORMATS = {".onnx": "onnx", ".pt": "torch", ".pth": "torch"}

__all__ = ["NETWORK_FORMATS", "load_audited_network"]


def load_audited_network(path: str | Path, model: FlatModel, *, allow_pickle: bool = False) -> tuple[ReluNetwork, str, str]:
    """Load a network file and check it against the model's network inputs.

    Returns ``(network, format, names_from)`` where ``format`` is ``json``/``onnx``/``torch`` and
    ``names_from`` says where the input names came from (``"file"`` or ``"model"``, for formats
    whose file does not name its inputs).

    Raises
    ------
    InputError
        Unreadable file, or inputs that are not the model's (one line naming the field).
    """
    from verify.network import load_network

    p = Path(path)
    if p.is_dir():
        raise InputError(f"{p}: is a directory, not a network file")
    if not p.is_file():
        raise InputError(f"{p}: no such network file")
    fmt = NETWORK_FORMATS.get(p.suffix.lower(), "json")
    expected = list(model.network_inputs)
    names_from = "file"
    if fmt == "json":
        net = load_network(p)
    else:
        try:
            net = load_network(p, allow_pickle=allow_pickle)
        except InputError as exc:
            if "does not name its inputs" not in str(exc):
                raise
            names_from = "model"
            net = load_network(p, inputs=expected, allow_pickle=allow_pickle)
    if net.n_inputs != len(expected):
        raise InputError(f"{p}: inputs: the network takes {net.n_inputs} inputs ({', '.join(net.inputs)}), "
                         f"the model {model.name} has {len(expected)} network inputs ({', '.join(expected)})")
    if list(net.inputs) != expected:
        raise InputError(f"{p}: inputs: expected {expected} (the network inputs of model {model.name}, in order), "
                         f"found {list(net.inputs)}")
    return net, fmt, names_from
