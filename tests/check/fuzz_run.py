"""The fuzzer's harness: run the kernel on a mutated certificate with a hang detector, ask the
oracle about whatever the kernel accepts, and keep the statistics.

Properties (each mutated certificate):

1. the kernel returns or raises :class:`verify.check.CheckFailure`; anything else is a crash;
2. it finishes within :data:`HANG_SECONDS` (a hang detector, not a timing goal);
3. what it accepts is not found false by the oracle: for ``"verified"`` no finding against the
   claim, for ``"refuted"`` the counterexample really is one (see :mod:`.fuzz_oracle`).

Finding kinds listed in :data:`OPEN` are defects of the kernel that are known and pinned by an
``xfail`` regression test in ``test_fuzz.py``; they are counted and reported but do not fail the
fuzzer. Kinds in :data:`OBSERVED` are not false claims and are only counted. ``FUZZ_STRICT=1``
enforces :data:`OPEN` too, ``FUZZ_STRICT=2`` also :data:`OBSERVED`.
"""

from __future__ import annotations

import collections
import json
import os
import signal
import time
import traceback
from pathlib import Path
from typing import Any

from verify.check import CheckFailure, check_certificate, load_exact

from . import fuzz_certs
from .fuzz_mutate import Mutated
from .fuzz_oracle import judge

#: Wall-clock limit of one kernel check.
HANG_SECONDS = 10.0

#: Finding kinds tolerated for now (kind -> why). Empty: every kind is enforced.
OPEN: dict[str, str] = {}

#: Observation kinds: counted and reported, never a failure (they are not false claims).
OBSERVED: frozenset[str] = frozenset({"refuted-unchecked"})

#: Where failing certificates are written (set by the tests to a tmp dir).
FAILURE_DIR: Path | None = None


class Hang(BaseException):
    """Raised by the alarm: not an Exception, so that no ``except Exception`` in the kernel eats it."""


def _alarm(signum: int, frame: Any) -> None:
    raise Hang()


class Stats:
    """Counters of one fuzz run (printed in the terminal summary and written as JSON)."""

    def __init__(self) -> None:
        self.examples = 0
        self.mutations = 0
        self.outcomes: collections.Counter[str] = collections.Counter()
        self.by_cert: collections.Counter[str] = collections.Counter()
        self.accepted_by_cert: collections.Counter[str] = collections.Counter()
        self.tolerated: collections.Counter[str] = collections.Counter()
        self.tolerated_examples: dict[str, str] = {}
        self.observed: collections.Counter[str] = collections.Counter()
        self.observed_examples: dict[str, str] = {}
        self.catch_all: collections.Counter[str] = collections.Counter()
        self.catch_all_examples: dict[str, str] = {}
        self.failures: collections.Counter[str] = collections.Counter()  # incl. hypothesis' shrinking replays
        self.kernel_seconds = 0.0
        self.oracle_seconds = 0.0
        self.slowest = (0.0, "")
        self.started = time.perf_counter()

    def to_dict(self) -> dict[str, Any]:
        return {
            "mutated_certificates": self.examples,
            "mutations": self.mutations,
            "outcomes": dict(self.outcomes),
            "by_certificate": dict(self.by_cert),
            "accepted_by_certificate": dict(self.accepted_by_cert),
            "tolerated_findings": dict(self.tolerated),
            "tolerated_examples": self.tolerated_examples,
            "observations": dict(self.observed),
            "observation_examples": self.observed_examples,
            "catch_all_structure_failures": dict(self.catch_all),
            "catch_all_examples": self.catch_all_examples,
            "failing_examples_incl_shrinking": dict(self.failures),
            "kernel_seconds": round(self.kernel_seconds, 2),
            "oracle_seconds": round(self.oracle_seconds, 2),
            "slowest_check": {"seconds": round(self.slowest[0], 3), "mutation": self.slowest[1]},
            "wall_seconds": round(time.perf_counter() - self.started, 1),
        }

    def line(self) -> str:
        o = self.outcomes
        acc = o["verified"] + o["refuted"] + o["inconclusive"]
        return (f"{self.examples} mutated certificates ({self.mutations} mutations): {acc} accepted "
                f"({o['verified']} verified, {o['refuted']} refuted, {o['inconclusive']} inconclusive), "
                f"{self.examples - acc} rejected; crashes {self.failures['crash']}, hangs {self.failures['hang']}, "
                f"false accepts {self.failures['false-accept']} (counting shrinking replays); tolerated findings "
                f"{dict(self.tolerated) or 0}; kernel {self.kernel_seconds:.1f} s, oracle {self.oracle_seconds:.1f} s")


#: Every stats object of the session (the terminal summary prints them).
RUNS: dict[str, Stats] = {}


def strict(level: int = 1) -> bool:
    try:
        return int(os.environ.get("FUZZ_STRICT", "0") or 0) >= level
    except ValueError:
        return True


def _save(m: Mutated, what: str) -> str:
    if FAILURE_DIR is None:
        return ""
    FAILURE_DIR.mkdir(parents=True, exist_ok=True)
    p = FAILURE_DIR / f"{what}-{m.name}-{abs(hash(m.text)) % 10**8}.json"
    p.write_text(m.text)
    (p.with_suffix(".log")).write_text("\n".join(m.log) + "\n")
    return f" (written to {p})"


def run_kernel(text: str) -> tuple[dict[str, Any] | None, CheckFailure | None, float]:
    """The kernel on ``text`` under the hang detector: (summary, failure, seconds)."""
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, HANG_SECONDS)
    t = time.perf_counter()
    try:
        return check_certificate(load_exact(text)), None, time.perf_counter() - t
    except CheckFailure as exc:
        return None, exc, time.perf_counter() - t
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def check_one(m: Mutated, stats: Stats) -> None:
    """The three properties for one mutated certificate (AssertionError on a violation)."""
    text = m.text
    stats.examples += 1
    stats.mutations += len(m.log)
    stats.by_cert[m.name] += 1
    try:
        res, fail, secs = run_kernel(text)
    except Hang:
        stats.failures["hang"] += 1
        raise AssertionError(f"HANG: the kernel ran over {HANG_SECONDS} s on {m!r}{_save(m, 'hang')}") from None
    except Exception as exc:  # noqa: BLE001 - any other exception is the crash we look for
        stats.failures["crash"] += 1
        tb = traceback.format_exc(limit=6)
        raise AssertionError(f"CRASH: {type(exc).__name__}: {exc} on {m!r}{_save(m, 'crash')}\n{tb}") from None
    stats.kernel_seconds += secs
    if secs > stats.slowest[0]:
        stats.slowest = (secs, repr(m))
    if secs > HANG_SECONDS:
        stats.failures["hang"] += 1
    assert secs <= HANG_SECONDS, f"HANG: the kernel took {secs:.1f} s on {m!r}{_save(m, 'hang')}"
    if fail is not None:
        stats.outcomes[f"rejected:{fail.link}"] += 1
        msg = str(fail)
        if "malformed certificate (" in msg or "exceeds the kernel's limits (" in msg:
            key = msg.split("(", 1)[1].split(":")[0].split(")")[0]
            stats.catch_all[key] += 1
            stats.catch_all_examples.setdefault(key, f"{m!r}: {msg[:200]}")
        return
    status = res.get("status") if isinstance(res, dict) else None
    assert status in ("verified", "refuted", "inconclusive"), f"kernel returned {res!r} on {m!r}"
    stats.outcomes[status] += 1
    if status == "inconclusive":
        data = json.loads(text) if text else None
        assert isinstance(data, dict) and data.get("status") == "inconclusive", (
            f"the kernel says inconclusive for a certificate whose status is {data.get('status')!r}: {m!r}")
        return
    stats.accepted_by_cert[m.name] += 1
    ref = fuzz_certs.genuine(m.name)
    t = time.perf_counter()
    findings = judge(text, status, ref, fuzz_certs.known_keys_for(text, ref))
    stats.oracle_seconds += time.perf_counter() - t
    bad = []
    for f in findings:
        if f.kind in OBSERVED and not strict(2):
            stats.observed[f.kind] += 1
            stats.observed_examples.setdefault(f.kind, f"{m!r}: {f.message}")
        elif f.kind in OPEN and not strict():
            stats.tolerated[f.kind] += 1
            stats.tolerated_examples.setdefault(f.kind, f"{m!r}: {f.message}")
        else:
            bad.append(f)
    if bad:
        stats.failures["false-accept"] += 1
    assert not bad, (f"FALSE ACCEPT: the kernel says {status!r} for {m!r}, but the oracle finds:\n  "
                     + "\n  ".join(map(str, bad)) + _save(m, "false-accept"))
