"""Import and export of torch networks (``nn.Sequential`` of Linear/ReLU, or its ``state_dict``).

torch is imported lazily: only reading or writing a torch file needs it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from verify.errors import InputError, VerifyError
from verify.files.jsonio import check_input_file
from verify.network.core import ReluNetwork, build_network, input_names


def network_from_torch(obj: Any, *, inputs: Sequence[str] | None, source: str = "torch network") -> ReluNetwork:
    """Convert an ``nn.Sequential`` (Linear / ReLU alternating, Linear last) or a ``state_dict``
    of such a Sequential into a :class:`ReluNetwork`."""
    import torch

    weights: list[np.ndarray] = []
    biases: list[np.ndarray] = []
    if isinstance(obj, torch.nn.Module):
        mods = list(obj.children()) if isinstance(obj, torch.nn.Sequential) else None
        if mods is None:
            raise InputError(f"{source}: expected an nn.Sequential of Linear/ReLU, found {type(obj).__name__}")
        expect_linear = True
        for k, m in enumerate(mods):
            if isinstance(m, torch.nn.Linear) and expect_linear:
                weights.append(m.weight.detach().double().numpy())
                b = m.bias.detach().double().numpy() if m.bias is not None else np.zeros(m.out_features)
                biases.append(b)
                expect_linear = False
            elif isinstance(m, torch.nn.ReLU) and not expect_linear:
                expect_linear = True
            elif isinstance(m, torch.nn.Identity):
                continue
            else:
                raise InputError(
                    f"{source}: unsupported layer {k} ({type(m).__name__}); expected Linear and ReLU alternating"
                )
        if expect_linear:
            raise InputError(f"{source}: the last layer must be Linear (no ReLU on the output)")
    elif isinstance(obj, dict):
        keys = [k for k in obj if k.endswith(".weight")]
        if not keys:
            raise InputError(f"{source}: state_dict has no '*.weight' entries")

        def order(key: str) -> tuple[int, ...]:
            parts = key[: -len(".weight")].split(".")
            try:
                return tuple(int(p) for p in parts if p.isdigit()) or (0,)
            except ValueError:  # pragma: no cover - isdigit guards
                return (0,)

        for key in sorted(keys, key=order):
            prefix = key[: -len(".weight")]
            W = obj[key]
            b = obj.get(prefix + ".bias")
            if W.ndim != 2:
                raise InputError(f"{source}: '{key}' is not a matrix (only Linear layers are supported)")
            weights.append(W.detach().double().numpy())
            biases.append(b.detach().double().numpy() if b is not None else np.zeros(W.shape[0]))
    else:
        raise InputError(f"{source}: expected an nn.Sequential or a state_dict, found {type(obj).__name__}")
    names = input_names(weights[0].shape[1], inputs, source)
    return build_network(names, weights, biases, source=source)


def load_torch(path: Path, *, inputs: Sequence[str] | None, allow_pickle: bool = False) -> ReluNetwork:
    """Read a ``.pt``/``.pth`` file holding a state_dict (or, with ``allow_pickle``, a pickled Sequential).

    State dicts are read with ``weights_only=True``. A pickled module needs ``weights_only=False``,
    which runs arbitrary code from the file: it is refused unless the caller passes
    ``allow_pickle=True`` (the CLI's ``--allow-pickle``) for a file it trusts, and even then tried
    only after the safe read failed.
    """
    import torch

    check_input_file(path, what="torch file")
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except Exception:
        if not allow_pickle:
            raise InputError(f"{path}: not a state_dict readable with weights_only=True; loading a pickled torch "
                             f"module runs code from the file: pass --allow-pickle only if you trust it") from None
        try:
            obj = torch.load(path, map_location="cpu", weights_only=False)
        except Exception as exc:  # noqa: BLE001 - any unreadable file is bad input
            raise InputError(f"{path}: not a readable torch file ({type(exc).__name__})") from None
    if isinstance(obj, dict) and "state_dict" in obj and isinstance(obj["state_dict"], dict):
        if inputs is None and isinstance(obj.get("inputs"), list):
            inputs = obj["inputs"]
        obj = obj["state_dict"]
    try:
        return network_from_torch(obj, inputs=inputs, source=str(path))
    except VerifyError:
        raise
    except (ValueError, TypeError, KeyError, IndexError, AttributeError, RuntimeError) as exc:
        # e.g. a state_dict whose entries are not tensors, or tensors of a dtype torch cannot cast
        raise InputError(f"{path}: not a supported torch network ({type(exc).__name__}: "
                         f"{str(exc).splitlines()[0] if str(exc) else 'malformed contents'})") from None


def network_to_torch(net: ReluNetwork) -> Any:
    """An ``nn.Sequential`` (float64) computing exactly the same function."""
    import torch

    mods: list[Any] = []
    for k, (W, b) in enumerate(zip(net.weights, net.biases)):
        lin = torch.nn.Linear(W.shape[1], W.shape[0]).double()
        with torch.no_grad():
            lin.weight.copy_(torch.from_numpy(np.array(W)))
            lin.bias.copy_(torch.from_numpy(np.array(b)))
        mods.append(lin)
        if k < len(net.weights) - 1:
            mods.append(torch.nn.ReLU())
    return torch.nn.Sequential(*mods)


def save_torch(net: ReluNetwork, path: str | Path) -> None:
    """Save ``{"state_dict": ..., "inputs": [...]}`` (readable with ``weights_only=True``)."""
    import torch

    torch.save({"state_dict": network_to_torch(net).state_dict(), "inputs": list(net.inputs)}, str(path))
