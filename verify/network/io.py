"""Reading and writing network files. JSON is native; ONNX and torch files are imported by
:mod:`verify.network.onnx_io` and :mod:`verify.network.torch_io` (lazy: their libraries load only
when such a file is read)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Sequence

from verify.errors import InputError
from verify.files.jsonio import check_input_file, read_json
from verify.files.outpaths import atomic_write_text
from verify.network.core import ReluNetwork


def load_network(path: str | Path, *, inputs: Sequence[str] | None = None, allow_pickle: bool = False) -> ReluNetwork:
    """Load a network from JSON, ONNX (``.onnx``) or torch (``.pt``/``.pth``) format.

    ``inputs`` names the inputs for formats that do not carry the contract's names (ONNX, torch).
    ``allow_pickle`` admits torch files that hold a pickled module (loading one runs code from the
    file; refused by default).
    """
    p = Path(path)
    check_input_file(p, what="network file")
    suffix = p.suffix.lower()
    if suffix == ".onnx":
        from verify.network.onnx_io import load_onnx

        return load_onnx(p, inputs=inputs)
    if suffix in (".pt", ".pth"):
        from verify.network.torch_io import load_torch

        return load_torch(p, inputs=inputs, allow_pickle=allow_pickle)
    net = ReluNetwork.from_dict(read_json(p, what="network file"), source=str(p))
    if inputs is not None and tuple(inputs) != net.inputs:
        raise InputError(f"{p}.inputs: expected {', '.join(inputs)}, found {', '.join(net.inputs)}")
    return net


def save_network(net: ReluNetwork, path: str | Path) -> None:
    """Write the JSON network format atomically (no half-written file on failure)."""
    atomic_write_text(Path(path), json.dumps(net.to_dict(), indent=1, allow_nan=False) + "\n")
