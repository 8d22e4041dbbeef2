"""The network as a mixed-integer program: the big-M Pyomo block (:mod:`.bigm`, its formulation
in LaTeX in the docstring) and what it computes by MILP: exact output ranges and per-neuron
bounds (:mod:`.extremes`). Built from :mod:`verify.network` and :mod:`verify.bounds`."""
