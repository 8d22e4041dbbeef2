"""tests/check: the certificate fuzzer reports how many mutations it tried in the terminal summary."""

from __future__ import annotations

import sys
from typing import Any


def pytest_terminal_summary(terminalreporter: Any) -> None:
    run = sys.modules.get("tests.check.fuzz_run")
    if run is None or not getattr(run, "RUNS", None):
        return
    terminalreporter.section("certificate fuzzer")
    total = sum(s.examples for s in run.RUNS.values())
    for name, stats in run.RUNS.items():
        terminalreporter.write_line(f"{name}: {stats.line()}")
    terminalreporter.write_line(f"total: {total} mutated certificates")
