"""verify: certified invariant sets for differentially flat systems with ReLU-network constraints.

Pipeline (one module per stage)::

    model -> network -> bounds -> regions / milp encoding -> level -> errorbound / inclusion
          -> certificate -> check (trusted kernel) -> control, report, audit
"""

from .errors import DimensionError, DomainError, IllPosedError, InputError, Verdict, VerifyError
from .network import ReluNetwork, load_network, save_network

__version__ = "0.1.0"

__all__ = [
    "__version__",
    "VerifyError",
    "InputError",
    "DimensionError",
    "IllPosedError",
    "DomainError",
    "Verdict",
    "ReluNetwork",
    "load_network",
    "save_network",
]
