"""Stage ``level``: the invariant level ``c`` of ``E(P, c) = {z : z'Pz <= c}`` inside the safe set.

From the network and its certified error bound (:mod:`verify.epsilon`), the workspace, the
dynamics and a gain (:mod:`verify.gains`), read as a :class:`LevelProblem` (:mod:`.problem`).
Methods, one module each:

* :mod:`.qp` -- per-region QPs over the activation regions (:func:`level_qp`, eq:manyQPs);
* :mod:`.miqp` -- branch and bound over the big-M encoding with HiGHS QP relaxations
  (:func:`level_miqp`, eq:InvarianceMIQP), independent of the regions;
* :mod:`.scip` -- the optional SCIP cross-check on the same MIQP (:func:`verify.level.scip.level_scip`);
* :mod:`.proof` -- the activation-tree inclusion proof with dual multipliers, checked by the kernel;
* :mod:`.inclusion` -- the second-pass MILP counterexample search for the inclusion;
* :mod:`.invariance` -- the closed-loop simulation in original coordinates.

What the methods share (:class:`LevelResult`, the workspace faces, the witness re-evaluation) is
in :mod:`.result`; :func:`compute_level` dispatches by name (:mod:`.methods`). Importing this
package loads neither Pyomo nor a solver; the inclusion search and SCIP load them when run.
"""

from verify.level.methods import METHODS, compute_level
from verify.level.miqp import level_miqp
from verify.level.problem import NOT_INVARIANT, LevelProblem, check_decay, decay_status, input_map
from verify.level.qp import level_qp
from verify.level.result import LevelResult, workspace_faces

__all__ = [
    "METHODS",
    "NOT_INVARIANT",
    "LevelProblem",
    "LevelResult",
    "check_decay",
    "compute_level",
    "decay_status",
    "input_map",
    "level_miqp",
    "level_qp",
    "workspace_faces",
]
