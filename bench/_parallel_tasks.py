"""Tasks of bench/bench_parallel.py's overhead case (module-level, so that workers import them)."""

from __future__ import annotations

import time


def ctx() -> None:
    return None


def empty(_: None, x: int) -> int:
    return x


def busy(_: None, x: int) -> int:
    t = time.perf_counter()
    while time.perf_counter() - t < 1e-3:
        pass
    return x
