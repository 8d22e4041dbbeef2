"""Small genuine certificates for the fuzzer, produced on the fly by the real pipeline.

Each is certified once per test session (a few seconds in all) at the current certificate format,
so nothing needs regenerating when the format changes. The kernel checks each in about 2-60 ms
(the shipped ``proofs/quad1d.json`` takes seconds: far too slow to fuzz).

=======================  =================================================================  ======
name                     how it is produced                                                 status
=======================  =================================================================  ======
``quad_paper``           ``certify_model("quad1d", config="paper")``: tight epsilon          verified
                         (target ratio 1.01), the level set by the workspace face z2 = 1.5
``quad_net``             ``certify_model("quad1d", epsilon_target_ratio=5)``: the default    verified
                         workspace, a loose epsilon (few boxes), the level set by the network
``aircraft``             ``certify_model("aircraft", epsilon_target_ratio=1.5)``             verified
``quad_direct``          ``certify_direct_model("quad1d", rel_tol=0.1)``                     verified
``aircraft_direct``      ``certify_direct_model("aircraft", rel_tol=0.1)``                   verified
``quad_inconclusive``    ``certify_model("quad1d", gain_name="lmi_k0.01", ...)``: the         inconclusive
                         inclusion proof does not clear the level
``quad_refuted_eps``     derived from ``quad_paper``: epsilon halved (below the witness),    refuted
                         the witness point as the ``epsilon`` counterexample
``quad_refuted_incl``    derived from ``quad_net``: the level raised to level_upper.value,   refuted
                         the level_upper point as the ``inclusion`` counterexample
``abstract_refuted``     derived from ``quad_refuted_incl``: model, system and              refuted
                         epsilon_lower null (an abstract problem: epsilon taken as given)
``format1_paper``        ``proofs/format1/quad1d_paper.json`` as shipped (the format-1       verified
                         regression certificate; skipped when absent)
=======================  =================================================================  ======

The pipeline never emits a refuted certificate for the shipped models (its second pass finds no
counterexample to a level it has proven), so the two refuted ones are derived programmatically
from genuine output, in the layout :mod:`verify.certify.pipeline` writes (``counterexample`` with
``kind``/``point``; ``reason``); they are not hand-written JSON.
"""

from __future__ import annotations

import copy
import functools
import json
from fractions import Fraction
from pathlib import Path
from typing import Any, Callable

from verify.certify.direct import certify_direct_model
from verify.certify.pipeline import certify_model

from .fuzz_oracle import key_paths


def _plain(cert: dict[str, Any]) -> dict[str, Any]:
    """The certificate as it reads back from its file (plain JSON types)."""
    return json.loads(json.dumps(cert, sort_keys=True))


def _produce(fn: Callable[[], Any], want: str) -> dict[str, Any]:
    out = fn()
    cert = _plain(out.certificate)
    assert cert["status"] == want, (cert["status"], cert.get("reason"))
    return cert


def _refuted_epsilon(base: dict[str, Any]) -> dict[str, Any]:
    c = copy.deepcopy(base)
    c["status"] = "refuted"
    c["epsilon"] = str(Fraction(str(base["epsilon_lower"]["value"])) / 2)
    c["counterexample"] = {"kind": "epsilon", "point": list(base["epsilon_lower"]["point"])}
    c["reason"] = "the error at the counterexample exceeds epsilon"
    return c


def _refuted_inclusion(base: dict[str, Any]) -> dict[str, Any]:
    c = copy.deepcopy(base)
    c["status"] = "refuted"
    c["level"] = base["level_upper"]["value"]
    c["counterexample"] = {"kind": "inclusion", "point": list(base["level_upper"]["point"])}
    c["reason"] = "a point of E(P, level) violates the tightened constraint"
    return c


def _abstract(base: dict[str, Any]) -> dict[str, Any]:
    c = copy.deepcopy(base)
    c["model"] = c["system"] = c["epsilon_lower"] = None
    return c


_SPECS: dict[str, Callable[[], dict[str, Any]]] = {
    "quad_paper": lambda: _produce(lambda: certify_model("quad1d", config="paper", gain_name="paper_clf"), "verified"),
    "quad_net": lambda: _produce(lambda: certify_model("quad1d", gain_name="paper_clf", epsilon_target_ratio=5.0), "verified"),
    "aircraft": lambda: _produce(lambda: certify_model("aircraft", epsilon_target_ratio=1.5), "verified"),
    "quad_direct": lambda: _produce(lambda: certify_direct_model("quad1d", gain_name="paper_clf", rel_tol=0.1), "verified"),
    "aircraft_direct": lambda: _produce(lambda: certify_direct_model("aircraft", rel_tol=0.1), "verified"),
    "quad_inconclusive": lambda: _produce(
        lambda: certify_model("quad1d", gain_name="lmi_k0.01", epsilon_target_ratio=5.0), "inconclusive"),
    "quad_refuted_eps": lambda: _refuted_epsilon(genuine("quad_paper")),
    "quad_refuted_incl": lambda: _refuted_inclusion(genuine("quad_net")),
    "abstract_refuted": lambda: _abstract(genuine("quad_refuted_incl")),
}

FORMAT1 = Path(__file__).resolve().parents[2] / "proofs" / "format1" / "quad1d_paper.json"
if FORMAT1.is_file():
    _SPECS["format1_paper"] = lambda: json.loads(FORMAT1.read_text())

NAMES: tuple[str, ...] = tuple(_SPECS)


@functools.lru_cache(maxsize=None)
def _genuine(name: str) -> str:
    return json.dumps(_SPECS[name](), sort_keys=True)


def genuine(name: str) -> dict[str, Any]:
    """A fresh copy of the genuine certificate ``name`` (plain JSON types)."""
    return json.loads(_genuine(name))


@functools.lru_cache(maxsize=None)
def _known_by_format() -> dict[Any, frozenset[str]]:
    out: dict[Any, set[str]] = {}
    for name in NAMES:
        cert = genuine(name)
        out.setdefault(cert.get("format"), set()).update(key_paths(cert))
    return {k: frozenset(v) for k, v in out.items()}


def known_keys_for(text: str, reference: dict[str, Any]) -> set[str]:
    """Normalised key paths of the genuine certificates of the same format (that of ``text`` when
    it names a format a genuine certificate has, else that of ``reference``): a key elsewhere
    outside ``summary`` is unknown."""
    known = _known_by_format()
    try:
        fmt = json.loads(text).get("format")
    except (ValueError, AttributeError):
        fmt = None
    return set(known.get(fmt) or known.get(reference.get("format")) or ())
