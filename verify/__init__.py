"""verify: certified invariant sets for differentially flat systems with ReLU-network constraints.

Pipeline (one module per stage)::

    model -> network -> bounds -> regions / milp encoding -> level -> errorbound / inclusion
          -> certificate -> check (trusted kernel) -> control, report, audit

The Python API (:mod:`verify.api`) on objects::

    model = verify.load_model("quad1d")               # or verify.FlatModel.define(...)
    net = verify.load_network("models/quad1d/network.json")
    gain = verify.load_gain(model, "paper_clf")       # or verify.Gain.from_matrices(K, P, kappa)
    cert = verify.certify(model, net, gain)           # -> verify.Certificate (the kernel's verdict)
    verify.check("quad1d.json")                       # the trusted kernel
    m.net = verify.NetworkBlock(net, lower=.., upper=..)   # the big-M block in a Pyomo model

The package namespace is lazy (PEP 562): ``import verify`` and ``import verify.check`` load no
other module of the toolkit and no numeric library, so the trusted kernel starts fast and stands
apart; the names below are imported on first use.

Two API functions share their names with subpackages: ``verify.check`` is the kernel's subpackage
(``from verify.check import check_file``) and, called, :func:`verify.api.check`;
``verify.certify`` is the certificates' subpackage and, called, :func:`verify.api.certify`. When
the import system binds either subpackage to its name here, the module object is given a class
whose ``__call__`` imports :mod:`verify.api` and calls the function; the subpackages' code is
unchanged (the kernel stays standard library + python-flint).
"""

from __future__ import annotations

import importlib
import sys
import types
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
    "FlatModel": ".model",
    "load_model": ".model",
    "define_model": ".model",
    "Gain": ".gains",
    "lqr_gain": ".gains",
    "lmi_gain": ".gains",
    "load_gain": ".api",
    "Certificate": ".api",
    "NetworkBlock": ".encoding.block",
}

#: Subpackages that are also callable (see the module docstring): name -> :mod:`verify.api` function.
_CALLABLE = {"check": "check", "certify": "certify"}

__all__ = ["__version__", *_EXPORTS, *_CALLABLE]


class _CallableModule(types.ModuleType):
    """The class given to the subpackages ``verify.check`` and ``verify.certify`` once imported:
    calling the module calls :func:`verify.api.check` / :func:`verify.api.certify`."""

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        api = importlib.import_module(".api", __name__)
        return getattr(api, _CALLABLE[self.__name__.rsplit(".", 1)[1]])(*args, **kwargs)


class _Package(types.ModuleType):
    """The class of the ``verify`` module: when the import system binds a subpackage of
    :data:`_CALLABLE` as an attribute, it is made callable first (:class:`_CallableModule`)."""

    def __setattr__(self, name: str, value: Any) -> None:
        if name in _CALLABLE and type(value) is types.ModuleType and value.__name__ == f"{__name__}.{name}":
            value.__class__ = _CallableModule
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


def __getattr__(name: str) -> Any:
    if name in _CALLABLE:  # the subpackage, imported on first use (made callable as it is bound)
        return importlib.import_module(f".{name}", __name__)
    if name == "api":  # ``verify.api.certify`` without ``import verify.api`` first
        return importlib.import_module(".api", __name__)
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'verify' has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS) | set(_CALLABLE))
