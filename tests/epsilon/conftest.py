"""Fixtures shared by the error-bound tests: the shipped Quad1D model and network."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from verify.model import load_model
from verify.network import ReluNetwork, load_network

QUAD = Path(__file__).resolve().parents[2] / "models" / "quad1d"


@pytest.fixture(scope="module")
def quad() -> tuple[Any, ReluNetwork]:
    """The shipped Quad1D model and its 3-5-1 network."""
    return load_model("quad1d"), load_network(QUAD / "network.json")
