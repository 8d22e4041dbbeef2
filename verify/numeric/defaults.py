"""Defaults of the certify stages that several layers show: each stage's keyword default, the
command line's help text and the Python API's signature take theirs from here (one definition;
tests/certify/test_defaults.py holds every user to it).

A light module on purpose: the command line imports it to build its help texts, which must not
load the stages themselves (scipy, pyomo) before a command is chosen.
"""

from __future__ import annotations

__all__ = ["AUDIT_EPSILON_SECONDS", "DIRECT_MAX_BOXES", "EPSILON_TARGET_RATIO", "ERROR_SEARCH_MAX_BOXES", "REFIT_SEARCH_BUDGET", "REFIT_SEARCH_ROUNDS",
           "REFIT_SEARCH_SECONDS", "SECOND_PASS_ERROR_BOXES", "SECOND_PASS_ERROR_NODES", "SECOND_PASS_ERROR_SECONDS"]

#: Default target ratio of the error-bound refinement (:func:`verify.epsilon.certify_epsilon`): the
#: box tree is refined until the certified epsilon is at most this multiple of its witness (> 1;
#: smaller is tighter and slower).
EPSILON_TARGET_RATIO = 1.01
#: Default box budget of the error search (:func:`verify.epsilon.search.search_error_counterexample`;
#: the second pass on the error bound and the audit's claim search). Running out is
#: ``'inconclusive'``, never unsound.
ERROR_SEARCH_MAX_BOXES = 5000
#: The second pass's error search in ``verify certify`` (:func:`verify.certify.outcome.second_pass`)
#: stops at a budget of work, not of time, so that its result, which the certificate records, is
#: the same on any machine (in process or on workers, a fast or a loaded machine): at most this many
#: boxes and this many MILP branch-and-bound nodes in all (HiGHS's count, deterministic).
#: Measured 2026-12-20 (2 cores): the boxes cost 0.04-0.1 s each on the shipped networks up to 32
#: neurons (quad1d tight: 350 boxes in 20 s; maglev 446; arm2's tau1 verifies after 217 boxes and
#: 2,151 nodes in 28 s; aircraft tight after 351), the MILP nodes dominate at 3-32-32-1 (6,363 nodes
#: in 40 s, 65 boxes): 400 boxes keep every second pass that verified within 20 s verified. The
#: clock (``SECOND_PASS_ERROR_SECONDS``, or the run's ``--time-limit``) only guards against a
#: pathological solve; a search it cuts records that it did (figures that depend on timing are
#: left out).
SECOND_PASS_ERROR_BOXES = 400
SECOND_PASS_ERROR_NODES = 4000
SECOND_PASS_ERROR_SECONDS = 300.0
#: Seconds of ``verify audit``'s error-bound refinement (:func:`verify.audit.audit_network`: the
#: audit reports within a time budget; a refinement stopped by it leaves a valid, looser bound and
#: says so). ``verify certify``'s refinement has no clock unless ``--time-limit`` is given.
AUDIT_EPSILON_SECONDS = 120.0
#: Default box budget of one branch and bound of the direct route (:mod:`verify.direct`). Running
#: out is inconclusive (fixed level) or leaves a larger gap (best first): never unsound.
DIRECT_MAX_BOXES = 400_000
#: Search rounds of the training refit by default (:func:`verify.training.train_for_sup`; points
#: above the sampled sup found by the error search; ``verify train --search-rounds K``), the box
#: budget of each search (which makes it deterministic; about 5 s at three inputs and 32 neurons)
#: and a time limit that only guards against a pathological search (reaching it would make the
#: refit depend on the machine's speed). Off by default, measured: at four inputs (models/maglev,
#: 4-16-1) the search finds points 8-19 % above the refit's 100,000-point validation sup in under a
#: second each, yet the output layer refitted with them is no better on a dense 2,000,000-point
#: sample (0.18038 with and without: the rest of the error is in the hidden layers); at three
#: (Quad1D, 32 neurons) it finds none in 15 s. What the rounds buy is an honest refit sup (0.1786
#: instead of 0.1622 there), at seconds a round.
REFIT_SEARCH_ROUNDS = 0
REFIT_SEARCH_BUDGET = 100
REFIT_SEARCH_SECONDS = 120.0
