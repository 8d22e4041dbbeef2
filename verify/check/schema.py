"""Which fields a certificate may carry, per format; everything else is a ``structure`` failure.

Rule (contracts section 3): every field outside ``summary`` is checked by the kernel or absent.
Format 2 (written since issue 9) keeps informational data in ``summary`` only. Format 1 (the first
shipped certificates) is still checked; the few descriptive fields it carried outside ``summary``
are listed in :data:`LEGACY_INFORMATIONAL` and are the only unchecked fields the kernel accepts.
"""

from __future__ import annotations

from typing import Any

from .numbers import CheckFailure

FORMAT_1 = "flatcert-certificate/1"
FORMAT_2 = "flatcert-certificate/2"
FORMATS = (FORMAT_1, FORMAT_2)

#: Fields of every certificate (``null`` where the contract allows it).
TOP_REQUIRED = frozenset({
    "format", "model", "system", "network", "workspace", "u_bar", "u_scale", "epsilon", "epsilon_lower",
    "A", "B", "K", "P", "kappa", "level", "level_upper", "status", "proof",
})
#: Fields allowed in some certificates: ``summary`` (informational, never trusted), ``method``
#: (``"direct"``), ``counterexample`` (``"refuted"`` only), ``reason`` (a non-verified status's
#: explanation, claims nothing).
TOP_OPTIONAL = frozenset({"summary", "method", "counterexample", "reason"})

SYSTEM_KEYS = frozenset({
    "name", "states", "input", "flat", "parameters", "definitions", "dynamics", "maps",
    "u_bar", "u_scale", "u_e", "workspace", "network_inputs",
})
NETWORK_KEYS = frozenset({"inputs", "layers"})

#: Format 1 only: descriptive fields outside ``summary`` that the kernel declares informational
#: (they state nothing the claim depends on). Format 2 moved them into ``summary``.
LEGACY_INFORMATIONAL = {
    "": frozenset({"gain", "tools"}),
    "system": frozenset({"description", "config", "network", "phi_u_expanded"}),
    "network": frozenset({"input_lower", "input_upper", "model", "config"}),
    "counterexample": frozenset({"violation"}),
}


def keys(obj: Any, where: str, *, required: frozenset[str] | set[str], optional: frozenset[str] | set[str] = frozenset()) -> dict[str, Any]:
    """``obj`` as a dict with exactly the required keys plus some of the optional ones."""
    if not isinstance(obj, dict):
        raise CheckFailure("structure", f"{where or 'certificate'}: expected a JSON object, found {_kind(obj)}")
    missing = sorted(required - obj.keys())
    if missing:
        raise CheckFailure("structure", f"{_at(where, missing[0])}: missing")
    unknown = sorted(obj.keys() - required - optional)
    if unknown:
        raise CheckFailure("structure", f"{_at(where, unknown[0])}: unknown field (informational data belongs in 'summary')")
    return obj


def legacy(fmt: str, section: str) -> frozenset[str]:
    """The informational keys a format-1 certificate may carry in ``section`` (none in format 2)."""
    return LEGACY_INFORMATIONAL.get(section, frozenset()) if fmt == FORMAT_1 else frozenset()


def _at(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def _kind(x: Any) -> str:
    return "null" if x is None else type(x).__name__
