"""The invariant level: per-region QPs and the branch-and-bound MIQP over the big-M encoding
(:mod:`.core`), the activation-tree inclusion proof with dual multipliers (:mod:`.proof`,
:mod:`.inclusion`, which also holds the second-pass MILP counterexample search), the SCIP
cross-check (:mod:`.scip`) and the closed-loop simulation in original coordinates
(:mod:`.invariance`). From the regions, bounds, encodings and gains."""
