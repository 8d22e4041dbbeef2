"""The result type of the bounds stage, :class:`NeuronBounds`, and the validation of an input box."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from verify.errors import DimensionError, InputError
from verify.network.core import ReluNetwork
from verify.numeric import tolerances as tol
from verify.numeric.arrays import readonly

__all__ = ["NeuronBounds", "check_box"]


def check_box(net: ReluNetwork, lower: ArrayLike, upper: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Validate an input box for ``net``: two finite vectors of length ``net.n_inputs``, lower <= upper.

    Parameters
    ----------
    net
        The network.
    lower, upper
        The box.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        ``lower`` and ``upper`` as float arrays.

    Raises
    ------
    DimensionError
        Wrong length or shape.
    InputError
        NaN or infinite entries, or ``lower > upper`` somewhere.
    """
    out = []
    for name, v in (("lower", lower), ("upper", upper)):
        try:
            a = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"{name}: expected {net.n_inputs} numbers, found {v!r}") from None
        if a.shape != (net.n_inputs,):
            raise DimensionError(
                f"{name}: expected {net.n_inputs} entries ({', '.join(net.inputs)}), "
                f"found shape {'x'.join(map(str, a.shape)) or 'scalar'}"
            )
        if not np.all(np.isfinite(a)):
            raise InputError(f"{name}: expected finite numbers, found {a.tolist()}")
        out.append(a)
    lo, hi = out
    bad = np.nonzero(lo > hi)[0]
    if bad.size:
        i = int(bad[0])
        raise InputError(f"lower: exceeds upper at {net.inputs[i]} ({lo[i]} > {hi[i]})")
    return lo, hi


@dataclass(frozen=True, eq=False)
class NeuronBounds:
    """Valid pre-activation bounds of every hidden neuron (and the output) over an input box.

    Attributes
    ----------
    input_lower, input_upper
        The box.
    lower, upper
        One array per hidden layer: bounds of the pre-activation ``W_k h_{k-1} + b_k``.
    output_lower, output_upper
        Bounds of the network output over the box.
    method
        ``'interval'``, ``'lp'`` or ``'milp'`` (the strongest method that was applied).
    stable_tol
        Margin of the stability test (``tolerances.STABLE_TOL``).
    """

    input_lower: np.ndarray
    input_upper: np.ndarray
    lower: tuple[np.ndarray, ...]
    upper: tuple[np.ndarray, ...]
    output_lower: float
    output_upper: float
    method: str = "interval"
    stable_tol: float = tol.STABLE_TOL

    def __post_init__(self) -> None:
        object.__setattr__(self, "input_lower", readonly(self.input_lower))
        object.__setattr__(self, "input_upper", readonly(self.input_upper))
        object.__setattr__(self, "lower", tuple(readonly(a) for a in self.lower))
        object.__setattr__(self, "upper", tuple(readonly(a) for a in self.upper))
        object.__setattr__(self, "output_lower", float(self.output_lower))
        object.__setattr__(self, "output_upper", float(self.output_upper))
        if self.input_lower.shape != self.input_upper.shape or self.input_lower.ndim != 1:
            raise DimensionError("input_lower: expected a vector of the same length as input_upper")
        if len(self.lower) != len(self.upper):
            raise DimensionError(
                f"lower: expected as many layers as upper ({len(self.upper)}), found {len(self.lower)}"
            )
        for k, (lo, hi) in enumerate(zip(self.lower, self.upper)):
            if lo.ndim != 1 or lo.shape != hi.shape:
                raise DimensionError(f"lower[{k}]: expected a vector of the shape of upper[{k}] {hi.shape}")
            if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
                raise InputError(f"lower[{k}]: bounds must be finite (big-M values are never placeholders)")
            if np.any(lo > hi):
                raise InputError(f"lower[{k}]: exceeds upper[{k}]")
        if not (math.isfinite(self.output_lower) and math.isfinite(self.output_upper)):
            raise InputError("output_lower: bounds must be finite")
        if self.output_lower > self.output_upper:
            raise InputError("output_lower: exceeds output_upper")
        if self.method not in ("interval", "lp", "milp"):
            raise InputError(f"method: expected 'interval', 'lp' or 'milp', found {self.method!r}")

    # -- derived ---------------------------------------------------------------------------------
    @property
    def hidden_sizes(self) -> tuple[int, ...]:
        """The widths of the hidden layers."""
        return tuple(a.size for a in self.lower)

    @property
    def stable_active(self) -> tuple[np.ndarray, ...]:
        """Per layer, neurons proven active over the box (pre-activation >= 0): ``z = \\hat z``."""
        return tuple(readonly(lo >= self.stable_tol, bool) for lo in self.lower)

    @property
    def stable_inactive(self) -> tuple[np.ndarray, ...]:
        """Per layer, neurons proven inactive over the box (pre-activation <= 0): ``z = 0``."""
        return tuple(readonly(hi <= -self.stable_tol, bool) for hi in self.upper)

    @property
    def unstable(self) -> tuple[np.ndarray, ...]:
        """Per layer, neurons that need a binary."""
        return tuple(
            readonly(~(a | i), bool) for a, i in zip(self.stable_active, self.stable_inactive)
        )

    @property
    def n_unstable(self) -> int:
        """The number of unstable neurons (binaries of the big-M encoding)."""
        return int(sum(int(u.sum()) for u in self.unstable))

    def post_activation_bounds(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of ``relu`` of layer ``k``'s pre-activations (0 for stable inactive neurons)."""
        lo, hi = np.maximum(self.lower[k], 0.0), np.maximum(self.upper[k], 0.0)
        off = self.stable_inactive[k]
        return np.where(off, 0.0, lo), np.where(off, 0.0, hi)

    def check_network(self, net: ReluNetwork) -> None:
        """Raise :class:`DimensionError` unless these bounds have the shapes of ``net``."""
        if self.input_lower.size != net.n_inputs:
            raise DimensionError(
                f"bounds: expected {net.n_inputs} inputs, found {self.input_lower.size}"
            )
        if self.hidden_sizes != net.hidden_sizes:
            raise DimensionError(
                f"bounds: expected hidden sizes {net.hidden_sizes}, found {self.hidden_sizes}"
            )

    def widths(self) -> np.ndarray:
        """All hidden pre-activation widths ``upper - lower``, concatenated."""
        return np.concatenate([hi - lo for lo, hi in zip(self.lower, self.upper)])

    # -- serialisation ---------------------------------------------------------------------------
    def __eq__(self, other: object) -> bool:
        return isinstance(other, NeuronBounds) and self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]

    def to_dict(self) -> dict[str, Any]:
        """The bounds as JSON-ready data."""
        return {
            "input_lower": self.input_lower.tolist(),
            "input_upper": self.input_upper.tolist(),
            "lower": [a.tolist() for a in self.lower],
            "upper": [a.tolist() for a in self.upper],
            "output_lower": self.output_lower,
            "output_upper": self.output_upper,
            "method": self.method,
            "stable_tol": self.stable_tol,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> NeuronBounds:
        """The inverse of :meth:`to_dict`; a missing key raises :class:`InputError`."""
        for key in ("input_lower", "input_upper", "lower", "upper", "output_lower", "output_upper"):
            if key not in d:
                raise InputError(f"bounds: missing key '{key}'")
        return cls(
            input_lower=np.asarray(d["input_lower"], dtype=float),
            input_upper=np.asarray(d["input_upper"], dtype=float),
            lower=tuple(np.asarray(a, dtype=float) for a in d["lower"]),
            upper=tuple(np.asarray(a, dtype=float) for a in d["upper"]),
            output_lower=d["output_lower"],
            output_upper=d["output_upper"],
            method=d.get("method", "interval"),
            stable_tol=d.get("stable_tol", tol.STABLE_TOL),
        )
