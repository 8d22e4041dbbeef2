"""The approximation error bound epsilon = sup over the workspace of |phi_u/u_scale - N|:
rigorous enclosures, the certified box tree (branch and bound), the MILP counterexample search
and the paper's grid estimate (:mod:`.core`). From the model, the network and the encodings."""
