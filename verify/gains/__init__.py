r"""Gains: the feedback K, Lyapunov matrix P and decay rate kappa the level stage works with.

From the model's flat dynamics :math:`\dot z = Az + Bv` (:mod:`verify.model`), this stage computes
a gain :math:`v = Kz` with :math:`V(z) = z^\top P z` and

.. math::

    (A+BK)^\top P + P(A+BK) \preceq -\kappa P, \qquad P = P^\top \succ 0
    \qquad \text{(eq:CLF\_derivative)},

and validates it exactly, for m >= 1 inputs (B n x m, K m x n; docs/multi_input.md). A
:class:`Gain` *is* its exact rationals (``K_exact``, ``P_exact``,
``kappa_exact``); its float arrays are their nearest doubles. Every builder re-validates its output
with :func:`validate_gain` in rational arithmetic and never returns an unvalidated gain.

Modules
-------
:mod:`.gain`
    the result types :class:`Gain`, :class:`GainCheck`;
:mod:`.numbers`
    reading exact numbers (floats as the decimals their ``repr`` spells) and rounding for
    publication;
:mod:`.dynamics`
    the chain of integrators and the block Brunovsky form (m inputs), checked copies of (A, B),
    the float decay rate;
:mod:`.validate`
    exact validation of the decay condition (and the Proposition 3 diagnostic);
:mod:`.design`
    the designs: ``lmi`` (eq:LMIGainPara, max log det in closed form), ``lqr``, ``lyapunov``,
    ``mpc`` (Proposition 3);
:mod:`.presets`
    ``models/<name>/gains.toml`` (kind ``preset`` holds explicit numbers, e.g. the paper's P).

The exact matrix arithmetic is :mod:`verify.numeric.linalg`.
"""

from verify.gains.design import lmi_gain, lqr_gain, lyapunov_gain, mpc_gain, solve_care
from verify.gains.dynamics import block_brunovsky, brunovsky, decay_rate, exact_dynamics, float_dynamics
from verify.gains.gain import GAIN_KINDS, Gain, GainCheck
from verify.gains.numbers import exact_matrix, exact_value, exact_vector
from verify.gains.presets import (
    default_gain_name,
    gain_from_spec,
    list_gains,
    load_gain,
    load_model_and_gain,
    model_gain,
)
from verify.gains.validate import LyapunovMismatch, lyapunov_mismatch, validate_gain

__all__ = [
    "GAIN_KINDS",
    "Gain",
    "GainCheck",
    "LyapunovMismatch",
    "block_brunovsky",
    "brunovsky",
    "decay_rate",
    "default_gain_name",
    "exact_dynamics",
    "exact_matrix",
    "exact_value",
    "exact_vector",
    "float_dynamics",
    "gain_from_spec",
    "list_gains",
    "lmi_gain",
    "load_gain",
    "load_model_and_gain",
    "lqr_gain",
    "lyapunov_gain",
    "lyapunov_mismatch",
    "model_gain",
    "mpc_gain",
    "solve_care",
    "validate_gain",
]
