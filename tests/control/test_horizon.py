"""Horizon search: doubling then bisection finds the shortest feasible N; the margin rule."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from verify.control import NotApplicableError
from verify.control.horizon import shortest_feasible_horizon, with_margin


@given(n_star=st.integers(1, 300), n_start=st.integers(1, 20))
def test_finds_the_threshold(n_star, n_start):
    calls = []

    def feasible_at(N):
        calls.append(N)
        return N >= n_star, "ok" if N >= n_star else "infeasible"

    hs = shortest_feasible_horizon(feasible_at, n_start=n_start, n_max=400)
    assert hs.n_min == n_star
    assert len(calls) == len(set(calls)) <= 2 * 9 + 2  # no N built twice; about 2 log2(N) builds
    assert hs.n_used == with_margin(hs.n_min)


def test_margin_rule():
    assert with_margin(5) == 7 and with_margin(20) == 24 and with_margin(49) == 59


def test_nothing_feasible():
    with pytest.raises(NotApplicableError, match="no feasible horizon up to N = 64"):
        shortest_feasible_horizon(lambda N: (False, "infeasible"), n_start=4, n_max=64)
