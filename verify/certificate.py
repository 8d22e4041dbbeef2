"""Assembling, writing and reading certificates (contracts section 3) with exact numbers.

A certificate states exact objects: every number is written as a decimal string or a ``"p/q"``
ratio (or a JSON number, which denotes the decimal it spells). The producer computes in doubles and
leaves the margins that make the written claim true; :mod:`verify.check` re-validates it.
"""

from __future__ import annotations

import json
import math
from decimal import ROUND_CEILING, ROUND_FLOOR, Decimal, localcontext
from fractions import Fraction
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from . import __version__
from .exact import exact_str

FORMAT = "flatcert-certificate/1"

#: The certified level is the computed optimum times (1 - LEVEL_BACKOFF), rounded down: the room
#: that lets floating-point multipliers prove it exactly. Larger is safer, smaller is tighter.
LEVEL_BACKOFF = 1e-7
#: level_upper witness: the optimum's point scaled by (1 + this) so that it violates exactly.
UPPER_SCALE = 1e-9


def round_decimal(x: float, digits: int, *, up: bool) -> str:
    """``x`` rounded outward (up or down) to ``digits`` significant decimal digits, as a string;
    the result is a bound of the exact binary value of ``x`` in the direction asked."""
    if x == 0 or not math.isfinite(x):
        return "0" if x == 0 else str(x)
    d = Decimal(x)  # exact binary value
    with localcontext() as ctx:
        ctx.prec = digits
        ctx.rounding = ROUND_CEILING if up else ROUND_FLOOR
        r = +d
    s = format(r, "f")
    if "." in s:
        s = s.rstrip("0").rstrip(".")
    return s


def matrix_str(M: Sequence[Sequence[Fraction]]) -> list[list[str]]:
    return [[exact_str(v) for v in row] for row in M]


def write_certificate(cert: Mapping[str, Any], path: str | Path) -> None:
    """Write atomically, with sorted keys, so that equal inputs give byte-identical files."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_text(json.dumps(cert, indent=1, sort_keys=True) + "\n")
    tmp.replace(p)


def assemble(
    *,
    model: Any,
    network: Any,
    gain: Any,
    workspace: tuple[Sequence[Fraction], Sequence[Fraction]],
    epsilon: str,
    epsilon_lower: Mapping[str, Any] | None,
    level: str,
    level_upper: Mapping[str, Any] | None,
    status: str,
    proof: Mapping[str, Any],
    summary: Mapping[str, Any],
    counterexample: Mapping[str, Any] | None = None,
    reason: str | None = None,
) -> dict[str, Any]:
    """The certificate dictionary (contracts section 3) from the pieces computed by ``certify``."""
    n = gain.n
    A = [[1 if j == i + 1 else 0 for j in range(n)] for i in range(n)]
    B = [[1 if i == n - 1 else 0] for i in range(n)]
    net = network.to_dict()
    for key in ("training",):
        net.pop(key, None)
    cert: dict[str, Any] = {
        "format": FORMAT,
        "model": None if model is None else model.name,
        "system": None if model is None else model.to_dict(),
        "network": net,
        "workspace": {"lower": [exact_str(v) for v in workspace[0]], "upper": [exact_str(v) for v in workspace[1]]},
        "u_bar": exact_str(model.u_bar_exact) if model is not None else None,
        "u_scale": exact_str(model.u_scale_exact) if model is not None else "1",
        "epsilon": epsilon,
        "epsilon_lower": epsilon_lower,
        "A": A,
        "B": B,
        "K": [exact_str(v) for v in gain.K_exact],
        "P": matrix_str(gain.P_exact),
        "kappa": exact_str(gain.kappa_exact),
        "gain": {"name": gain.name, "kind": gain.kind, "objective": gain.objective, "notes": list(gain.notes)},
        "level": level,
        "level_upper": level_upper,
        "status": status,
        "proof": dict(proof),
        "summary": dict(summary),
        "tools": {"flatcert": __version__},
    }
    if counterexample is not None:
        cert["counterexample"] = dict(counterexample)
    if reason is not None:
        cert["reason"] = reason
    return cert


def point_str(z: np.ndarray) -> list[str]:
    """A point as the shortest decimals that read back as the same doubles (each denotes that
    decimal exactly in a certificate)."""
    return [repr(float(v)) for v in z]
