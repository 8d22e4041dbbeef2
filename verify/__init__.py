"""verify: certified invariant sets for differentially flat systems with ReLU-network constraints.

Pipeline (one module per stage)::

    model -> network -> bounds -> regions / milp encoding -> level -> errorbound / inclusion
          -> certificate -> check (trusted kernel) -> control, report, audit

The package namespace is lazy (PEP 562): ``import verify`` and ``import verify.check`` load no
other module of the toolkit and no numeric library, so the trusted kernel starts fast and stands
apart; the names below are imported on first use.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

#: public name -> the submodule that defines it
_EXPORTS = {
    "VerifyError": ".errors",
    "InputError": ".errors",
    "DimensionError": ".errors",
    "IllPosedError": ".errors",
    "DomainError": ".errors",
    "CertificateRejected": ".errors",
    "Verdict": ".errors",
    "ReluNetwork": ".network",
    "load_network": ".network",
    "save_network": ".network",
}

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'verify' has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
