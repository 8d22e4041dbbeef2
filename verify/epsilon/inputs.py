"""The inputs every entry point of the error-bound stage checks first: the network matches the
model (:func:`check_pair`), the box is well formed (:func:`resolve_box`), the target is defined on
it (:func:`check_defined`), options are positive numbers (:func:`check_positive`) and margins
finite and >= 0 (:func:`check_margin`).

Each failure is a one-line :class:`~verify.errors.InputError`, :class:`~verify.errors.DimensionError`
or :class:`~verify.errors.DomainError` naming the argument.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, TypeVar

from verify.epsilon.numbers import ExactNumber, exact_value
from verify.errors import DimensionError, DomainError, InputError
from verify.network.core import ReluNetwork

if TYPE_CHECKING:  # pragma: no cover
    from fractions import Fraction

    from verify.model.model import FlatModel

__all__ = ["check_defined", "check_margin", "check_pair", "check_positive", "resolve_box"]

_N = TypeVar("_N", int, float)


def resolve_box(
    model: FlatModel, lower: Sequence[ExactNumber] | None, upper: Sequence[ExactNumber] | None
) -> tuple[list[Fraction], list[Fraction]]:
    """The box ``[lower, upper]`` as exact rationals, the model's workspace by default.

    Parameters
    ----------
    model
        The model (its network inputs name the coordinates; its workspace is the default).
    lower, upper
        One exact number per network input, or None for the workspace's bound.

    Returns
    -------
    tuple of list of Fraction
        ``(lower, upper)``, with ``lower[i] < upper[i]``.

    Raises
    ------
    DimensionError
        When a bound does not have one entry per network input.
    InputError
        When an entry is not an exact number or a lower bound is not below its upper bound.
    """
    wl, wu = model.workspace_exact
    d = len(model.network_inputs)
    lo = list(wl) if lower is None else [exact_value(x, f"lower[{i}]") for i, x in enumerate(lower)]
    hi = list(wu) if upper is None else [exact_value(x, f"upper[{i}]") for i, x in enumerate(upper)]
    if len(lo) != d or len(hi) != d:
        raise DimensionError(f"lower, upper: expected {d} bounds each ({', '.join(model.network_inputs)}), found {len(lo)}, {len(hi)}")
    for i, (a, b) in enumerate(zip(lo, hi)):
        if not a < b:
            raise InputError(f"lower: must be below upper at {model.network_inputs[i]} ({float(a)} >= {float(b)})")
    return lo, hi


def check_pair(model: FlatModel, net: ReluNetwork) -> None:
    """Check that ``net`` is a :class:`ReluNetwork` whose inputs are the model's network inputs.

    Parameters
    ----------
    model
        The model.
    net
        The network.

    Raises
    ------
    InputError
        When ``net`` is not a ReluNetwork.
    DimensionError
        When its inputs differ from ``model.network_inputs`` (names or order).
    """
    if not isinstance(net, ReluNetwork):
        raise InputError(f"net: expected a ReluNetwork, found {type(net).__name__}")
    if tuple(net.inputs) != tuple(model.network_inputs):
        raise DimensionError(f"net.inputs: expected {list(model.network_inputs)} (the model's network inputs), found {list(net.inputs)}")


def check_defined(model: FlatModel, lo: Sequence[Fraction], hi: Sequence[Fraction]) -> None:
    """Check (rigorously) that ``phi_u`` is defined on the whole box ``[lo, hi]``.

    Parameters
    ----------
    model
        The model.
    lo, hi
        The box, exact.

    Raises
    ------
    DomainError
        When ``phi_u`` is, or cannot be proven, defined everywhere on the box.
    """
    from verify.model.domain import check_defined_on

    try:
        check_defined_on(model, lo, hi)
    except DomainError as exc:
        raise DomainError(f"{model.source}: phi_u must be defined on the whole box where the error is bounded: {exc}") from None


def _is_finite_real(v: object) -> bool:
    """True when ``v`` is a finite ``int`` or ``float`` (a bool is not a number here)."""
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def check_positive(name: str, v: _N, *, integer: bool = False) -> _N:
    """Check that an option is a finite positive number (an int when ``integer``).

    Parameters
    ----------
    name
        The option's name, for the error message.
    v
        Its value.
    integer
        Require an ``int`` (bool is refused either way).

    Returns
    -------
    int or float
        ``v`` itself.

    Raises
    ------
    InputError
        When ``v`` is not such a number.
    """
    ok = _is_finite_real(v) and v > 0
    if integer:
        ok = ok and isinstance(v, int)
    if not ok:
        raise InputError(f"{name}: expected a positive {'integer' if integer else 'number'}, found {v!r}")
    return v


def check_margin(name: str, v: float) -> float:
    """Check that a margin or tolerance is a finite number >= 0.

    Parameters
    ----------
    name
        The option's name, for the error message.
    v
        Its value.

    Returns
    -------
    float
        ``v`` itself.

    Raises
    ------
    InputError
        When ``v`` is not such a number.
    """
    if not (_is_finite_real(v) and v >= 0):
        raise InputError(f"{name}: expected a finite number >= 0, found {v!r}")
    return v
