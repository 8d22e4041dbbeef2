"""A model defined in Python (issue 15): the pendulum of examples/pendulum from strings and from
sympy gives the model the folder gives; bad fields are one-line errors."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path
from typing import Any

import pytest

import verify
from verify.errors import DomainError, IllPosedError, InputError

ROOT = Path(__file__).resolve().parents[2]
PENDULUM = ROOT / "examples" / "pendulum"

FIELDS: dict[str, Any] = dict(
    description="Torque-driven pendulum: angle x1 (rad), angular rate x2 (rad/s); input: torque u (N m)",
    states=["x1", "x2"], flat=["z1", "z2"], input="u", u_bar="3", u_scale="1", u_e="0",
    network_inputs=["z1", "v"], network="network.json",
    parameters={"m": "1", "l": "0.5", "g": "9.81"},
    dynamics={"f": ["x2", "-(g/l)*sin(x1)"], "g": ["0", "1/(m*l**2)"]},
    maps={"phi_x": ["z1", "z2"], "phi_x_inv": ["x1", "x2"], "phi_u": "m*l**2*v + m*g*l*sin(z1)"},
    workspace={"z1": ["-1", "1"], "v": ["-8", "8"]},
)


@pytest.fixture(scope="module")
def folder_model() -> verify.FlatModel:
    return verify.load_model(PENDULUM)


def test_from_strings_equals_the_folder(folder_model: verify.FlatModel) -> None:
    model = verify.FlatModel.define("pendulum", **FIELDS)
    assert model.to_dict() == folder_model.to_dict()
    assert model.folder is None
    assert verify.define_model("pendulum", **FIELDS).to_dict() == folder_model.to_dict()


def test_from_sympy_equals_the_folder(folder_model: verify.FlatModel) -> None:
    sp = pytest.importorskip("sympy")
    x1, x2, z1, z2, v, m, l, g = sp.symbols("x1 x2 z1 z2 v m l g")
    fields = dict(FIELDS, parameters={"m": 1, "l": sp.Rational(1, 2), "g": sp.Rational("9.81")},
                  u_bar=sp.Integer(3), u_scale=1, u_e=0,
                  dynamics={"f": [x2, -(g / l) * sp.sin(x1)], "g": [0, 1 / (m * l**2)]},
                  maps={"phi_x": sp.Matrix([z1, z2]), "phi_x_inv": [x1, x2], "phi_u": m * l**2 * v + m * g * l * sp.sin(z1)})
    model = verify.FlatModel.define("pendulum", **fields)
    got, want = model.to_dict(), folder_model.to_dict()
    texts = {("dynamics", "f"), ("dynamics", "g"), ("maps", "phi_x"), ("maps", "phi_x_inv"), ("maps", "phi_u")}
    # every field but the expressions' text is the same; sympy orders the terms its own way, so the
    # expressions are compared as expressions (exactly, by sympy) and by their values
    for key in want:
        if key in ("dynamics", "maps", "phi_u_expanded"):
            continue
        assert got[key] == want[key], key
    params = {s: sp.Rational(str(val)) for s, val in zip((m, l, g), ("1", "0.5", "9.81"))}
    names = {n: sp.Symbol(n) for n in ("x1", "x2", "z1", "z2", "v", "m", "l", "g")}
    for table, key in texts:
        a, b = got[table][key], want[table][key]
        for ea, eb in zip([a] if isinstance(a, str) else a, [b] if isinstance(b, str) else b):
            diff = sp.sympify(ea, locals=names) - sp.sympify(eb, locals=names)
            assert sp.simplify(diff.subs(params)) == 0, (table, key, ea, eb)
    assert sp.simplify(sp.sympify(got["phi_u_expanded"], locals=names) - sp.sympify(want["phi_u_expanded"], locals=names)) == 0
    import numpy as np

    Z = np.array([[0.3, -0.2], [-0.9, 0.5]])
    V = np.array([1.5, -7.0])
    assert np.allclose(model.phi_u(Z, V), folder_model.phi_u(Z, V), rtol=1e-15, atol=0)


def test_the_defined_model_certifies_like_the_folder(folder_model: verify.FlatModel) -> None:
    model = verify.FlatModel.define("pendulum", **FIELDS)
    gain = verify.load_gain(folder_model)  # the folder's default (LMI) gain
    net = verify.load_network(PENDULUM / "network.json")
    a = verify.certify(model, net, gain, epsilon_target_ratio=5.0)
    b = verify.certify(folder_model, net, gain, epsilon_target_ratio=5.0)
    assert a.verified and a.to_dict() == b.to_dict()
    with pytest.raises(InputError, match="network: required for a model defined in Python"):
        verify.certify(model, gain=gain)
    with pytest.raises(InputError, match="no gains .* verify.Gain.from_matrices"):
        verify.load_gain(model)


def test_gain_from_matrices_is_exact(folder_model: verify.FlatModel) -> None:
    ref = verify.load_gain(folder_model)
    mine = verify.Gain.from_matrices([str(k) for k in ref.K_exact], [[str(x) for x in r] for r in ref.P_exact],
                                     str(ref.kappa_exact), name="mine")
    assert mine.K_exact == ref.K_exact and mine.P_exact == ref.P_exact and mine.kappa_exact == ref.kappa_exact
    assert mine.name == "mine" and mine.kind == "preset"
    g = verify.Gain.from_matrices([-1, Fraction(-3, 2)], [[0.5, 0.25], [0.25, "1/3"]], 0.1)
    assert g.K_exact == (Fraction(-1), Fraction(-3, 2)) and g.P_exact[1][1] == Fraction(1, 3)
    assert g.kappa_exact == Fraction(1, 10)  # a float is the decimal its repr spells
    with pytest.raises(verify.DimensionError, match="K"):
        verify.Gain.from_matrices([1, 2, 3], [[1, 0], [0, 1]], 1)
    with pytest.raises(InputError, match="kappa"):
        verify.Gain.from_matrices([1, 2], [[1, 0], [0, 1]], float("nan"))


def test_gains_given_with_a_defined_model() -> None:
    model = verify.FlatModel.define("pendulum", gains={"lmi": {"kind": "lmi", "kappa": "0.5"}}, **FIELDS)
    gain = verify.load_gain(model, "lmi")
    assert gain.kind == "lmi" and gain.kappa_exact == Fraction(1, 2)
    assert verify.lqr_gain(model.A, model.B, 1, 1).n == 2
    with pytest.raises(InputError, match=r"unknown gain 'nope' \(available: lmi\)"):
        verify.load_gain(model, "nope")


def test_bad_fields_are_one_line_errors() -> None:
    sp = pytest.importorskip("sympy")
    z1, v = sp.symbols("z1 v")
    cases: list[tuple[dict[str, Any], type[Exception], str]] = [
        (dict(parameters={"m": "1", "l": 0.5, "g": "9.81"}), InputError, r"parameters.l"),
        (dict(maps=dict(FIELDS["maps"], phi_u=sp.Abs(z1) + v)), InputError, r"maps.phi_u: unsupported sympy function Abs"),
        (dict(maps=dict(FIELDS["maps"], phi_u=sp.pi * z1 + v)), InputError, r"maps.phi_u: pi is not an exact rational"),
        (dict(maps=dict(FIELDS["maps"], phi_u=sp.Float("0.5") * z1 + v)), InputError, r"the float 0.5\d* is not exact"),
        (dict(maps=dict(FIELDS["maps"], phi_u=z1 ** sp.Rational(3, 2) + v)), InputError, r"exponent 3/2"),
        (dict(maps=dict(FIELDS["maps"], phi_u="m*l**2*v + m*g*l*sin(z1)*1.5")), IllPosedError, r"do not linearize"),
        (dict(maps=dict(FIELDS["maps"], phi_u="v + log(z1)")), DomainError, r"define_model\('pendulum'\): workspace"),
        (dict(workspace={"z1": ["0.5", "1"], "v": ["-8", "8"]}), IllPosedError, r"workspace.z1: the workspace must contain the origin"),
        (dict(colour="red"), InputError, r"unknown keyword\(s\) colour"),
    ]
    for override, exc, pattern in cases:
        with pytest.raises(exc, match=r"^define_model\('pendulum'\): " if "keyword" in pattern else pattern) as info:
            verify.FlatModel.define("pendulum", **dict(FIELDS, **override))
        assert "\n" not in str(info.value)
        assert str(info.value).startswith("define_model('pendulum'): "), str(info.value)
    with pytest.raises(InputError, match=r"missing keyword\(s\) workspace"):
        verify.FlatModel.define("pendulum", **{k: v for k, v in FIELDS.items() if k != "workspace"})


def test_import_verify_stays_light() -> None:
    import subprocess
    import sys

    code = ("import sys, verify; verify.FlatModel; "
            "print(sorted(m for m in ('sympy', 'pyomo', 'torch') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]"
    out = subprocess.run([sys.executable, "-c", "import sys, verify; print('numpy' in sys.modules)"],
                         capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "False"
