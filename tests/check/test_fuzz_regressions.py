"""Named regressions for what the certificate fuzzer found (each case is the shrunk example).

Found in the kernel of commit 1316fa3 (before the issue-9 rewrite) by the default run of
``test_fuzz.py``; all are rejected by the rewritten kernel (906f53e). Each test checks that the
kernel rejects the mutated certificate, quickly, and that the oracle says why the acceptance
would be wrong (so that the test documents a false accept, not a matter of taste).
"""

from __future__ import annotations

import json
import time
from typing import Any, Callable

import pytest

from verify.check import CheckFailure, check_certificate, load_exact

from .fuzz_certs import genuine, known_keys_for
from .fuzz_oracle import judge


def _set(path: tuple[Any, ...], value: Any) -> Callable[[dict[str, Any]], None]:
    def edit(c: dict[str, Any]) -> None:
        node = c
        for p in path[:-1]:
            node = node[p]
        node[path[-1]] = value(node[path[-1]]) if callable(value) else value
    return edit


CASES = [
    # (id, certificate, edit, the oracle's finding kind in the accepted certificate)
    ("dynamics-replaced-by-a-number", "quad_paper", _set(("system", "dynamics"), 0), "identity"),
    ("dynamics-replaced-by-its-json-text", "aircraft", _set(("system", "dynamics"), json.dumps), "identity"),
    ("direct-workspace-object-with-an-unknown-key", "quad_direct", _set(("workspace",), {"value": None}), "schema"),
    ("direct-u_bar-one-ulp-above-system-u_bar", "aircraft_direct", _set(("u_bar",), "500000.00000000006"), "duplicate"),
    ("refuted-workspace-one-ulp-wider-than-system-workspace", "quad_refuted_eps",
     _set(("workspace", "upper", 0), "1.5000000000000002"), "duplicate"),
    ("refuted-workspace-one-ulp-narrower-than-system-workspace", "quad_refuted_incl",
     _set(("workspace", "lower", 0), "-3.1999999999999997"), "duplicate"),
]


@pytest.mark.parametrize("name,edit,kind", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_fuzz_found_false_accept_is_rejected(name: str, edit: Callable[[dict[str, Any]], None], kind: str) -> None:
    cert = genuine(name)
    edit(cert)
    text = json.dumps(cert)
    status = cert["status"]
    findings = judge(text, status, genuine(name), known_keys_for(text, genuine(name)))
    assert kind in {f.kind for f in findings}, [str(f) for f in findings]
    with pytest.raises(CheckFailure):
        check_certificate(load_exact(text))


def test_fuzz_found_hang_fails_fast() -> None:
    """``level: "1e99999999"`` in a direct certificate ran for minutes (exact arithmetic on a
    hundred-million-digit integer); now a structure failure within the number limits."""
    cert = genuine("quad_direct")
    cert["level"] = "1e99999999"
    t = time.perf_counter()
    with pytest.raises(CheckFailure) as exc:
        check_certificate(load_exact(json.dumps(cert)))
    assert time.perf_counter() - t < 2.0
    assert exc.value.link == "structure"
