"""Proof that phi_u is defined on a whole box: branch and bound with interval arithmetic.

A box whose interval enclosure of phi_u evaluates without a domain violation is proven (every
subexpression is defined at every point of it). Otherwise the box midpoint is evaluated: if phi_u
is certainly undefined there, that point is reported; if not, the box is bisected along its widest
side (relative to the initial box) and both halves are examined. The search gives up after a
budget of boxes, which is not a proof either way and raises :class:`~verify.errors.DomainError`.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from fractions import Fraction
from typing import Protocol

from verify.errors import DimensionError, DomainError, InputError
from verify.model.evaluate import ExprDomainError, eval_interval
from verify.model.expr import Expr
from verify.model.interval import Interval, Scalar
from verify.numeric.exact import exact_number

logger = logging.getLogger(__name__)

#: Default number of boxes examined before :func:`check_defined_on` gives up.
DEFINED_MAX_BOXES = 4096


def _exact(x: Scalar, where: str) -> Fraction:
    if isinstance(x, float):
        return Fraction(x)  # the exact binary value
    if isinstance(x, Fraction):
        return x
    return exact_number(x, where)


def _fmt(names: Sequence[str], point: Sequence[Fraction]) -> str:
    return ", ".join(f"{n}={float(p):.9g}" for n, p in zip(names, point))


def check_expr_defined_on(
    expr: Expr,
    names: Sequence[str],
    lower: Sequence[Scalar],
    upper: Sequence[Scalar],
    *,
    label: str = "expression",
    max_boxes: int = DEFINED_MAX_BOXES,
) -> int:
    """Prove ``expr`` defined on the box ``[lower, upper]`` over the variables ``names``.

    Returns
    -------
    int
        The number of boxes examined (1 when the first enclosure succeeds).

    Raises
    ------
    DomainError
        ``"<label> undefined at point (...)"`` when a point where it is certainly undefined is found,
        or ``"<label> could not be proven defined ..."`` when the budget runs out.
    """
    d = len(names)
    if len(lower) != d or len(upper) != d:
        raise DimensionError(f"box: expected {d} lower and upper bounds ({', '.join(names)}), found {len(lower)}, {len(upper)}")
    lo0 = [_exact(x, f"box.lower[{k}]") for k, x in enumerate(lower)]
    hi0 = [_exact(x, f"box.upper[{k}]") for k, x in enumerate(upper)]
    for k in range(d):
        if lo0[k] > hi0[k]:
            raise InputError(f"box: lower bound of {names[k]} exceeds its upper bound")
    widths0 = [h - l for l, h in zip(lo0, hi0)]
    stack: list[tuple[list[Fraction], list[Fraction]]] = [(lo0, hi0)]
    count = 0
    last: ExprDomainError | None = None
    while stack:
        lo, hi = stack.pop()
        count += 1
        if count > max_boxes:
            raise DomainError(
                f"{label} could not be proven defined on the box within {max_boxes} boxes "
                f"(last failure on a box around ({_fmt(names, [(a + b) / 2 for a, b in zip(lo, hi)])}): {last})"
            )
        env = {n: Interval.of(a, b) for n, a, b in zip(names, lo, hi)}
        try:
            eval_interval(expr, env)
            continue
        except ExprDomainError as exc:
            last = exc
        mid = [(a + b) / 2 for a, b in zip(lo, hi)]
        try:
            eval_interval(expr, {n: Interval.point(m) for n, m in zip(names, mid)})
        except ExprDomainError as exc:
            if exc.certain:
                raise DomainError(f"{label} undefined at point ({_fmt(names, mid)}): {exc}") from None
        rel = [(b - a) / w if w > 0 else Fraction(0) for a, b, w in zip(lo, hi, widths0)]
        k = max(range(d), key=lambda i: rel[i]) if d else 0
        if d == 0 or rel[k] == 0:
            raise DomainError(f"{label} could not be proven defined at point ({_fmt(names, mid)}): {last}")
        left_hi = list(hi)
        left_hi[k] = mid[k]
        right_lo = list(lo)
        right_lo[k] = mid[k]
        stack.append((right_lo, list(hi)))
        stack.append((list(lo), left_hi))
    logger.debug("%s proven defined on the box with %d boxes", label, count)
    return count


class HasPhiU(Protocol):
    """What :func:`check_defined_on` reads of a model (a :class:`~verify.model.FlatModel`): this
    module stays below :mod:`verify.model.model`, which calls it at load."""

    @property
    def phi_u_expr(self) -> Expr:
        """phi_u as an expression over the network inputs."""
        ...

    @property
    def network_inputs(self) -> tuple[str, ...]:
        """The network input names, in order."""
        ...


def check_defined_on(
    model: HasPhiU,
    lower: Sequence[Scalar],
    upper: Sequence[Scalar],
    *,
    max_boxes: int = DEFINED_MAX_BOXES,
) -> int:
    """Prove that ``model.phi_u`` is defined on the box ``[lower, upper]`` given over the network
    inputs (phi_u depends on no other flat coordinate, which loading verifies).

    Endpoints may be floats (their exact binary value), ints, Fractions or decimal strings.

    Returns
    -------
    int
        Number of boxes examined.

    Raises
    ------
    DomainError
        If phi_u is undefined at some point of the box, or could not be proven defined within
        ``max_boxes`` boxes.
    """
    return check_expr_defined_on(
        model.phi_u_expr, model.network_inputs, lower, upper, label="phi_u", max_boxes=max_boxes
    )
