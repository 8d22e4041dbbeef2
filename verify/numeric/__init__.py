"""Numbers: exact numbers in text, directed rounding, read-only arrays, tolerances and input limits.

From the decimal or ``"p/q"`` spellings found in files, :mod:`.exact` gives exact rationals (the one
parser of exact numbers outside the kernel, :func:`exact_number`) and spells rationals back
(:func:`exact_str`); :mod:`.rounding` rounds rationals to the safe double (:func:`float_down`,
:func:`float_up`); :mod:`.arrays` makes the read-only arrays of frozen results (:func:`readonly`);
:mod:`.tolerances` names every tolerance with its safe direction; :mod:`.limits` the input limits
shared by every reader; :mod:`.linalg` the exact linear algebra.

The lowest stage: it imports nothing of the toolkit but :mod:`verify.errors`.
"""

from verify.numeric.arrays import readonly, readonly_or_none
from verify.numeric.exact import decimal_string, exact_number, exact_str, exact_string, is_terminating
from verify.numeric.rounding import float_down, float_up

__all__ = [
    "decimal_string",
    "exact_number",
    "exact_str",
    "exact_string",
    "float_down",
    "float_up",
    "is_terminating",
    "readonly",
    "readonly_or_none",
]
