"""Certificates: from a model, a network and a gain to a kernel-checked certificate file.

Procedure 1 end to end (:mod:`.pipeline`, :func:`certify_model` on a model name,
:func:`certify_objects` on a model, network(s) and gain): the certified error bound, the
level by two methods, the inclusion proof, the second pass, assembly and the trusted kernel's
verdict; the direct baseline's certificate, a box tree on phi_u alone (:mod:`.direct`,
:func:`certify_direct_model`, :func:`certify_direct_objects`). Certificates themselves: assembly with exact numbers, writing, and
reading for use through the kernel (:mod:`.certificate`, :func:`load_checked`), and decoding
their box trees into leaf boxes (:mod:`.boxtree`, :func:`decode_box_tree`).

The pipeline modules load on first use (PEP 562): reading a certificate or its box tree does not
import the solvers.

Called, this module is the Python API's :func:`verify.api.certify` (``verify.certify(model,
network, gain)``; see :mod:`verify`): the name belongs to both.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from verify.certify.boxtree import BoxTree, decode_box_tree
from verify.certify.certificate import assemble, load_checked, write_certificate

if TYPE_CHECKING:  # pragma: no cover
    from verify.certify.direct import certify_direct_model, certify_direct_objects
    from verify.certify.outcome import CertifyOutcome
    from verify.certify.pipeline import certify_model, certify_objects

__all__ = [
    "BoxTree",
    "CertifyOutcome",
    "assemble",
    "certify_direct_model",
    "certify_direct_objects",
    "certify_model",
    "certify_objects",
    "decode_box_tree",
    "load_checked",
    "write_certificate",
]

_LAZY = {"CertifyOutcome": "outcome", "certify_model": "pipeline", "certify_objects": "pipeline",
         "certify_direct_model": "direct", "certify_direct_objects": "direct"}


def __getattr__(name: str) -> object:
    if name in _LAZY:
        from importlib import import_module

        return getattr(import_module(f"verify.certify.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
