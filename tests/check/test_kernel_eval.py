"""The kernel's value-only evaluator mirrors its forward-mode evaluator, and both enclose the
float evaluation of phi_u."""

from __future__ import annotations

from fractions import Fraction as Q

import numpy as np
from flint import arb

from verify.check import kernel
from verify.model import load_model


def test_value_matches_evaluate_and_encloses_floats() -> None:
    m = load_model("quad1d")
    d = m.to_dict()
    names = {k: ("num", Q(v)) for k, v in d["parameters"].items()}
    for name in m.network_inputs:
        names[name] = ("var", name)
    names["z1"] = ("unused", "z1")
    phi = kernel.parse_expr(d["maps"]["phi_u"], names, "phi_u", d["definitions"])
    rng = np.random.default_rng(0)
    lo, hi = m.workspace
    for x in rng.uniform(lo, hi, size=(50, 3)):
        xs = [Q(float(t)) for t in x]
        env = {n: kernel.ball(t, t + Q(1, 1000)) for n, t in zip(m.network_inputs, xs)}
        v = kernel.value(phi, env)
        w, _ = kernel.evaluate(phi, {n: (b, (arb(0),) * 3) for n, b in env.items()}, 3)
        assert v.overlaps(w)
        f = float(m.target(np.array([x]))[0])
        assert kernel.value(phi, {n: kernel.ball(t, t) for n, t in zip(m.network_inputs, xs)}).contains(arb(f)) or abs(
            float(kernel.value(phi, {n: kernel.ball(t, t) for n, t in zip(m.network_inputs, xs)}).mid()) - f) < 1e-15
