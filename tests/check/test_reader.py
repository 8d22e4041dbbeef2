"""The strict certificate reader's fast paths (``verify.check.numbers``) against its plain rules.

The reader skips building a JSON path for every element unless something is rejected, parses JSON
numbers without the ratio form (JSON has none) and keeps short integers in a cache; each shortcut
must accept and reject exactly what the plain rule does, with the same message."""

from __future__ import annotations

import json
from fractions import Fraction
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from verify.check import CheckFailure, load_exact
from verify.check import numbers as N


def _plain_scan(data: Any) -> str | None:
    try:
        N._scan_paths(data)
    except CheckFailure as exc:
        return str(exc)
    return None


def _fast_scan(data: Any) -> str | None:
    try:
        N._scan(data)
    except CheckFailure as exc:
        return str(exc)
    return None


def _nested(depth: int, leaf: Any, wrap: str) -> Any:
    x = leaf
    for k in range(depth):
        x = [x] if (wrap == "list" or (wrap == "mixed" and k % 2)) else {"k": x}
    return x


leaves = st.one_of(st.integers(-5, 5).map(Fraction), st.just(N._BadNumber("1e999")), st.text(max_size=3), st.none())
trees = st.recursive(leaves, lambda kids: st.one_of(st.lists(kids, max_size=4),
                                                    st.dictionaries(st.text(max_size=2), kids, max_size=4)), max_leaves=30)


@settings(max_examples=300, deadline=None)
@given(trees)
def test_fast_scan_rejects_what_the_path_scan_rejects(data: Any) -> None:
    assert _fast_scan(data) == _plain_scan(data)


@pytest.mark.parametrize("wrap", ["list", "dict", "mixed"])
@pytest.mark.parametrize("depth", [N.MAX_NESTING - 1, N.MAX_NESTING, N.MAX_NESTING + 1])
@pytest.mark.parametrize("leaf", [Fraction(1), N._BadNumber("1e999"), [], {}])
def test_nesting_limit_at_its_edge(depth: int, wrap: str, leaf: Any) -> None:
    data = _nested(depth, leaf, wrap)
    assert _fast_scan(data) == _plain_scan(data)
    if depth == N.MAX_NESTING + 1 and leaf not in ([], {}):
        assert _fast_scan(data) is not None  # a number at depth 65 is rejected


json_numbers = st.one_of(
    st.integers(-10**6, 10**6).map(str),
    st.integers(-10**450, 10**450).map(str),
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
    st.builds(lambda m, f, e: f"{m}.{f}e{e}", st.integers(-999, 999), st.integers(0, 10**6), st.integers(-420, 420)),
)


@settings(max_examples=400, deadline=None)
@given(json_numbers)
def test_json_number_readers_equal_the_plain_parser(text: str) -> None:
    plain = N._parse_decimal(text)
    for reader in (N._json_number, N._json_int):
        got = reader(text)
        if plain is None:
            assert isinstance(got, N._BadNumber)
        else:
            assert isinstance(got, Fraction) and got == plain


def test_integer_cache_returns_the_right_value_every_time() -> None:
    for text in ["0", "-1", "7", "999", "-99", "1000", "-1000"] * 3:
        assert N._json_int(text) == Fraction(int(text))


def test_reader_end_to_end_messages_unchanged() -> None:
    """Rejections still name the offending element's path (the scan pops the last element first)."""
    with pytest.raises(CheckFailure, match=r"a\.b\[2\]: number 2e999 exceeds the limits"):
        load_exact('{"a": {"b": [1, 1e999, 2e999]}}')
    with pytest.raises(CheckFailure, match=r"key 'x' appears twice"):
        load_exact('{"x": 1, "y": 2, "x": 3}')
    with pytest.raises(CheckFailure, match="nested deeper than"):
        load_exact("[" * (N.MAX_NESTING + 1) + "1" + "]" * (N.MAX_NESTING + 1))
    deep_ok = "[" * N.MAX_NESTING + "1" + "]" * N.MAX_NESTING
    assert load_exact(deep_ok) == json.loads(deep_ok)
    assert load_exact('{"q": [0.1, -2, 3e-2]}') == {"q": [Fraction(1, 10), Fraction(-2), Fraction(3, 100)]}
