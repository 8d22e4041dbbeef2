"""Defaults of the certify stages that several layers show: each stage's keyword default, the
command line's help text and the Python API's signature take theirs from here (one definition;
tests/certify/test_defaults.py holds every user to it).

A light module on purpose: the command line imports it to build its help texts, which must not
load the stages themselves (scipy, pyomo) before a command is chosen.
"""

from __future__ import annotations

__all__ = ["DIRECT_MAX_BOXES", "EPSILON_TARGET_RATIO", "ERROR_SEARCH_MAX_BOXES"]

#: Default target ratio of the error-bound refinement (:func:`verify.epsilon.certify_epsilon`): the
#: box tree is refined until the certified epsilon is at most this multiple of its witness (> 1;
#: smaller is tighter and slower).
EPSILON_TARGET_RATIO = 1.01
#: Default box budget of the error search (:func:`verify.epsilon.search.search_error_counterexample`;
#: the second pass on the error bound and the audit's claim search). Running out is
#: ``'inconclusive'``, never unsound.
ERROR_SEARCH_MAX_BOXES = 5000
#: Default box budget of one branch and bound of the direct route (:mod:`verify.direct`). Running
#: out is inconclusive (fixed level) or leaves a larger gap (best first): never unsound.
DIRECT_MAX_BOXES = 400_000
