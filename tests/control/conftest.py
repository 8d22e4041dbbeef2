"""Shared fixtures of the controller tests: the model, the certificates (each checked by the kernel once
per session: about 4 s each) and cached closed-loop runs.

Each (controller, case) run at the default settings is simulated once per session and shared by the
tests that inspect it (constraint, convergence, monotonicity, feasibility).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parent.parent.parent
PROOFS = ROOT / "proofs"

_RUNS: dict[tuple[str, int], Any] = {}


@pytest.fixture(scope="session")
def quad1d() -> Any:
    from verify.model import load_model

    return load_model("quad1d")


@pytest.fixture(scope="session")
def clf_cert() -> Any:
    from verify.control import read_certificate

    return read_certificate(PROOFS / "quad1d.json")


@pytest.fixture(scope="session")
def fmpc_cert() -> Any:
    from verify.control import read_certificate

    return read_certificate(PROOFS / "quad1d_fmpc.json")


@pytest.fixture(scope="session")
def closed_loop() -> Any:
    """``closed_loop(controller, case)``: the default run, simulated once per session."""
    from verify.control import run

    def get(controller: str, case: int) -> Any:
        key = (controller, case)
        if key not in _RUNS:
            _RUNS[key] = run("quad1d", controller, case=case)
        return _RUNS[key]

    return get
