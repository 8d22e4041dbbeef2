r"""Audit of a trained network against a model: ``verify audit NETWORK --model MODEL``.

For a network trained elsewhere (JSON, ONNX or torch file) and a model's phi_u and workspace
:math:`Z_w`, :func:`audit_network` reports

* that the network's inputs are the model's network inputs (names, order, count; :mod:`.loading`);
* the full-dimensional activation regions inside :math:`Z_w` (:func:`verify.regions.enumerate_regions`)
  and, from them, the stable neurons (active on every region, or inactive on every region: dead)
  and the exact Lipschitz constant with respect to the Euclidean norm of the inputs,
  :math:`L = \max_{\text{regions } R} \|\nabla N|_R\|_2` (:mod:`.facts`);
* the exact output range :math:`[\min_{Z_w} N, \max_{Z_w} N]` by two MILPs with gap 0
  (:func:`verify.encoding.extremes.output_range`), cross-checked against the maximum of each region's affine
  piece over the region's vertices (an independent, solver-free computation);
* the certified error bound epsilon with its witness (:func:`verify.epsilon.certify_epsilon`);
* with ``claimed_epsilon``: a decision (:mod:`.claim`). The claim holds when the certified box tree
  proves a bound at most the claim (re-checked by the trusted kernel's epsilon link); it is false
  when a point of :math:`Z_w` has an error above it, re-evaluated rigorously (``arb`` for phi_u,
  exact rationals for the network) -- the witness first, then a refined tree, then the MILP
  counterexample search (:func:`verify.epsilon.search_error_counterexample`); otherwise it is
  undecided;
* with ``gain``: the largest certified level (the whole ``verify certify`` pipeline, kernel
  included) and the tightness ratio level / exact-constraint limit (ray casting on phi_u,
  :func:`verify.direct.ray_cast_limit`, an upper estimate of the limit: the ratio is a lower
  estimate of the true tightness; :mod:`.level`).

The result is an :class:`AuditResult` (:mod:`.result`); :mod:`.run` holds :func:`audit_network`.
:func:`audit_folder` (:mod:`.batch`, ``verify audit FOLDER``) audits every network file of a folder
with the same options, one engine task per network, into a :class:`BatchResult` (one
:class:`BatchRow` per file, in name order; a file that cannot be audited is a row with its error).

Exit codes (contracts section 5): 0 no claim or the claim holds, 1 the claim is false (the JSON
has ``"counterexample": {"point", "error"}``), 2 bad input, 3 undecided within the budget. A folder
exits with the most severe of its rows' codes in the order 1, 2, 3, 0 (:func:`batch_exit_code`).
"""

from verify.audit.claim import (
    CLAIM_MAX_LEAVES,
    CLAIM_TIME_LIMIT,
    ERROR_SEARCH_MAX_BOXES,
    ClaimOutcome,
    decide_claim,
    error_bound_claim,
    kernel_check_epsilon,
    parse_claim,
)
from verify.audit.batch import NETWORK_SUFFIXES, BatchResult, BatchRow, audit_folder, batch_exit_code, network_files
from verify.audit.facts import NetworkFacts, network_facts
from verify.audit.level import LevelOutcome, level_for_gain
from verify.audit.loading import NETWORK_FORMATS, load_audited_network
from verify.audit.result import AuditResult
from verify.audit.run import EPSILON_TARGET_RATIO, RANGE_AGREEMENT_RTOL, audit_network

__all__ = [
    "CLAIM_MAX_LEAVES",
    "CLAIM_TIME_LIMIT",
    "EPSILON_TARGET_RATIO",
    "ERROR_SEARCH_MAX_BOXES",
    "NETWORK_FORMATS",
    "NETWORK_SUFFIXES",
    "RANGE_AGREEMENT_RTOL",
    "AuditResult",
    "BatchResult",
    "BatchRow",
    "ClaimOutcome",
    "LevelOutcome",
    "NetworkFacts",
    "audit_folder",
    "audit_network",
    "batch_exit_code",
    "decide_claim",
    "error_bound_claim",
    "kernel_check_epsilon",
    "level_for_gain",
    "load_audited_network",
    "network_facts",
    "network_files",
    "parse_claim",
]
