"""Numbers: exact spellings of rationals (:mod:`.exact`), named tolerances with their safe
direction (:mod:`.tolerances`) and the input limits shared by every reader (:mod:`.limits`).

The lowest stage: it imports nothing of the toolkit but :mod:`verify.errors`.
"""
