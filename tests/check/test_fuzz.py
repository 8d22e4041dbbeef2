"""The certificate fuzzer (issue 9): mutate small genuine certificates and check that the kernel
never crashes, never hangs, and never accepts a certificate whose claim the independent oracle
(:mod:`.fuzz_oracle`: exact arithmetic, sampling and ray casting on the exact maps) finds false.

* ``make test``: :func:`test_fuzz` runs a fixed, derandomized number of mutations per genuine
  certificate (``FUZZ_DEFAULT_EXAMPLES`` each, 60 by default, a few hundred in all);
* ``make test-slow``: :func:`test_fuzz_long` runs seeded chunks (seed 1000, 1001, ...) for
  ``FUZZ_MINUTES`` minutes (30 by default) or ``FUZZ_EXAMPLES`` mutated certificates, whichever
  comes first.

Both print their counts in the terminal summary ("certificate fuzzer") and write them to
``fuzz_stats.json`` in the test's tmp dir (and to ``$FUZZ_REPORT`` when set); failing certificates
are written next to it. The oracle is itself tested first: it must find nothing against the
genuine certificates and must find each of a set of known-false edits.
"""

from __future__ import annotations

import json
import os
import time
from fractions import Fraction
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, Phase, given, seed, settings

from verify.check import check_certificate, load_exact

from . import fuzz_run
from .fuzz_certs import NAMES, genuine, known_keys_for
from .fuzz_mutate import Mutated, mutated
from .fuzz_oracle import Finding, judge

EXPECTED_STATUS = {name: ("inconclusive" if "inconclusive" in name else "refuted" if "refuted" in name else "verified")
                   for name in NAMES}
DEFAULT_EXAMPLES = int(os.environ.get("FUZZ_DEFAULT_EXAMPLES", "60"))


def kernel(cert: dict[str, Any]) -> dict[str, Any]:
    return check_certificate(load_exact(json.dumps(cert)))


def oracle(cert: dict[str, Any], status: str, name: str) -> list[Finding]:
    text = json.dumps(cert)
    return judge(text, status, genuine(name), known_keys_for(text, genuine(name)))


def kinds(findings: list[Finding]) -> set[str]:
    return {f.kind for f in findings}


# ------------------------------------------------------------------ the genuine certificates -----
@pytest.mark.parametrize("name", NAMES)
def test_genuine_certificates_check_fast_and_the_oracle_finds_nothing(name: str) -> None:
    cert = genuine(name)
    t = time.perf_counter()
    res = kernel(cert)
    seconds = time.perf_counter() - t
    assert res["status"] == EXPECTED_STATUS[name]
    assert seconds < 1.0, f"{name}: {seconds:.2f} s is too slow to fuzz"
    if res["status"] != "inconclusive":
        assert oracle(cert, res["status"], name) == []


# ------------------------------------------------------------------ the oracle sees false claims -
def _edit(name: str, fn: Any) -> dict[str, Any]:
    c = genuine(name)
    fn(c)
    return c


def _scale(x: Any, f: Fraction) -> str:
    q = Fraction(str(x)) * f
    return f"{q.numerator}/{q.denominator}"


ORACLE_CASES: list[tuple[str, str, Any, str, str]] = [
    # (certificate, what, edit, kind, status the kernel would claim)
    ("quad_net", "level +1 %", lambda c: c.update(level=_scale(c["level"], Fraction(101, 100))), "claim", "verified"),
    ("quad_net", "level +0.1 %", lambda c: c.update(level=_scale(c["level"], Fraction(1001, 1000))), "claim", "verified"),
    ("aircraft", "level +0.1 %", lambda c: c.update(level=_scale(c["level"], Fraction(1001, 1000))), "claim", "verified"),
    ("quad_paper", "level above the face cap", lambda c: c.update(level=_scale(c["level"], Fraction(10001, 10000))), "claim", "verified"),
    ("quad_paper", "epsilon -1 %", lambda c: c.update(epsilon=_scale(c["epsilon"], Fraction(99, 100))), "claim", "verified"),
    ("aircraft", "epsilon -50 %", lambda c: c.update(epsilon=_scale(c["epsilon"], Fraction(1, 2))), "claim", "verified"),
    ("quad_net", "output bias +0.05", lambda c: c["network"]["layers"][-1]["bias"].__setitem__(0, c["network"]["layers"][-1]["bias"][0] + 0.05), "claim", "verified"),
    ("quad_paper", "P not positive definite", lambda c: c["P"][1].__setitem__(1, "0.1"), "claim", "verified"),
    ("quad_paper", "kappa 0.2", lambda c: c.update(kappa="0.2"), "claim", "verified"),
    ("quad_paper", "workspace shrunk", lambda c: c["workspace"]["upper"].__setitem__(0, "1.4"), "claim", "verified"),
    ("quad_paper", "phi_u undefined (Gamma = 0.1)", lambda c: c["system"]["parameters"].update(Gamma="0.1"), "claim", "verified"),
    ("quad_direct", "direct level x1.5", lambda c: c.update(level=_scale(c["level"], Fraction(3, 2))), "claim", "verified"),
    ("aircraft_direct", "direct level +10 % (above level_upper)", lambda c: c.update(level=_scale(c["level"], Fraction(11, 10))), "claim", "verified"),
    ("quad_paper", "level_upper at the origin", lambda c: c["level_upper"].update(point=["0", "0", "0"]), "witness", "verified"),
    ("quad_paper", "epsilon_lower doubled", lambda c: c["epsilon_lower"].update(value=2 * c["epsilon_lower"]["value"]), "witness", "verified"),
    ("quad_refuted_eps", "epsilon counterexample below epsilon", lambda c: c.update(epsilon=genuine("quad_paper")["epsilon"]), "witness", "refuted"),
    ("quad_refuted_incl", "inclusion counterexample outside E", lambda c: c.update(level=genuine("quad_net")["level"]), "witness", "refuted"),
    ("quad_paper", "f changed", lambda c: c["system"]["dynamics"]["f"].__setitem__(1, "Gamma*sin(x3) - 0.31*x2"), "identity", "verified"),
    ("aircraft", "g changed", lambda c: c["system"]["dynamics"]["g"].__setitem__(1, "d2*cos(x1)/J + 1e-9"), "identity", "verified"),
    ("quad_direct", "phi_x_inv changed", lambda c: c["system"]["maps"]["phi_x_inv"].__setitem__(0, "x1 + 1e-12*x2"), "identity", "verified"),
    ("aircraft", "u_e changed", lambda c: c["system"].update(u_e="d1*l0/d2 + 1"), "identity", "verified"),
    ("quad_paper", "system.u_bar differs", lambda c: c["system"].update(u_bar="0.2"), "duplicate", "verified"),
    ("quad_paper", "system.workspace differs", lambda c: c["system"]["workspace"].update(z2=["-1.5", "1.6"]), "duplicate", "verified"),
    ("quad_paper", "an unknown key", lambda c: c.update(fuzz=0), "schema", "verified"),
    ("quad_paper", "level_upper missing", lambda c: c.pop("level_upper"), "schema", "verified"),
    ("quad_paper", "level 0 with N(0) above the bound", lambda c: (c.update(level="0"), c["network"]["layers"][-1]["bias"].__setitem__(0, c["network"]["layers"][-1]["bias"][0] + 0.5)), "level-zero", "verified"),
]


@pytest.mark.parametrize("name,what,edit,kind,status", ORACLE_CASES, ids=[f"{c[0]}: {c[1]}" for c in ORACLE_CASES])
def test_the_oracle_finds_known_false_claims(name: str, what: str, edit: Any, kind: str, status: str) -> None:
    found = oracle(_edit(name, edit), status, name)
    assert kind in kinds(found), f"{what}: expected a {kind!r} finding, got {[str(f) for f in found]}"


@pytest.mark.parametrize("name,what,edit", [
    ("quad_net", "level -1 %", lambda c: c.update(level=_scale(c["level"], Fraction(99, 100)))),
    ("quad_paper", "epsilon +50 %", lambda c: c.update(epsilon=_scale(c["epsilon"], Fraction(3, 2)))),
    ("quad_paper", "a parameter respelled", lambda c: c["system"]["parameters"].update(Gamma="20/2")),
    ("aircraft", "a weight nudged by one ulp", lambda c: c["network"]["layers"][0]["weight"][0].__setitem__(0, __import__("math").nextafter(c["network"]["layers"][0]["weight"][0][0], 1))),
    ("quad_paper", "f with a zero term", lambda c: c["system"]["dynamics"]["f"].__setitem__(0, "x2 + 0*x1")),
])
def test_the_oracle_accepts_true_claims(name: str, what: str, edit: Any) -> None:
    assert oracle(_edit(name, edit), "verified", name) == [], what


# ------------------------------------------------------------------ the fuzzer -------------------
def _record(tmp_path: Path, label: str, stats: fuzz_run.Stats) -> None:
    fuzz_run.RUNS[label] = stats
    out = json.dumps(stats.to_dict(), indent=1, sort_keys=True)
    (tmp_path / "fuzz_stats.json").write_text(out)
    if os.environ.get("FUZZ_REPORT"):
        Path(os.environ["FUZZ_REPORT"]).write_text(out)
    print(f"{label}: {stats.line()}")


def _fuzz(name: str, examples: int, stats: fuzz_run.Stats, *, derandomize: bool, seed_value: int | None = None) -> None:
    cert = genuine(name)

    @settings(max_examples=examples, derandomize=derandomize, deadline=None, database=None,
              phases=[Phase.explicit, Phase.generate, Phase.shrink], suppress_health_check=list(HealthCheck),
              print_blob=True)
    @given(mutated(name, cert))
    def body(m: Mutated) -> None:
        fuzz_run.check_one(m, stats)

    if seed_value is not None:
        body = seed(seed_value)(body)
    body()


@pytest.mark.parametrize("name", NAMES)
def test_fuzz(name: str, tmp_path: Path) -> None:
    """Deterministic (derandomized) mutations of one genuine certificate."""
    fuzz_run.FAILURE_DIR = tmp_path / "failures"
    stats = fuzz_run.RUNS.setdefault(f"default/{name}", fuzz_run.Stats())
    _fuzz(name, DEFAULT_EXAMPLES, stats, derandomize=True)
    _record(tmp_path, f"default/{name}", stats)
    assert stats.examples >= DEFAULT_EXAMPLES // 2


@pytest.mark.slow
def test_fuzz_long(tmp_path: Path) -> None:
    """Seeded chunks over every genuine certificate for FUZZ_MINUTES (or FUZZ_EXAMPLES)."""
    minutes = float(os.environ.get("FUZZ_MINUTES", "30"))
    cap = int(os.environ.get("FUZZ_EXAMPLES", "0")) or None
    chunk = int(os.environ.get("FUZZ_CHUNK", "200"))
    fuzz_run.FAILURE_DIR = tmp_path / "failures"
    stats = fuzz_run.Stats()
    fuzz_run.RUNS["slow"] = stats
    deadline = time.monotonic() + 60 * minutes
    i = 0
    try:
        while time.monotonic() < deadline and (cap is None or stats.examples < cap):
            name = NAMES[i % len(NAMES)]
            _fuzz(name, chunk if cap is None else min(chunk, cap - stats.examples), stats,
                  derandomize=False, seed_value=1000 + i)
            i += 1
    finally:
        _record(tmp_path, "slow", stats)
    assert stats.examples > 0
