"""Model files and FlatModel: loading, validation errors, flatness consistency, evaluators."""

from __future__ import annotations

import json
from decimal import Decimal
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from verify.errors import DimensionError, DomainError, IllPosedError, InputError
from verify.model import (
    FlatModel,
    check_defined_on,
    check_expr_defined_on,
    flatness_residual,
    load_model,
    parse,
    shipped_models,
    to_string,
    validate_model,
)
from verify.model.interval import Interval

MODELS = Path(__file__).resolve().parents[2] / "models"
QUAD = (MODELS / "quad1d" / "model.toml").read_text()
AIR = (MODELS / "aircraft" / "model.toml").read_text()


@pytest.fixture(scope="module")
def quad() -> FlatModel:
    return load_model("quad1d")


@pytest.fixture(scope="module")
def air() -> FlatModel:
    return load_model("aircraft")


def write_model(tmp_path: Path, text: str, *replacements: tuple[str, str], name: str = "m") -> Path:
    for old, new in replacements:
        assert old in text, old
        text = text.replace(old, new)
    folder = tmp_path / name
    folder.mkdir()
    (folder / "model.toml").write_text(text)
    return folder


# ---- the shipped models -----------------------------------------------------------------------
def test_shipped_models_and_public_api(quad, air):
    assert {"quad1d", "aircraft"} <= set(shipped_models())
    assert quad.name == "quad1d" and quad.n == 3
    assert quad.state_names == ("x1", "x2", "x3") and quad.flat_names == ("z1", "z2", "z3")
    assert quad.network_inputs == ("z2", "z3", "v")
    assert air.network_inputs == ("z1", "v")
    assert quad.u_bar_exact == Fraction(1745, 10000) and quad.u_bar == 0.1745
    assert quad.u_scale_exact == 1 and air.u_scale_exact == 100000 and air.u_scale == 1e5
    assert air.u_bar_exact == 500000
    assert air.u_e_exact == Fraction(4 * 250000, 42) and quad.u_e_exact == 0
    assert quad.parameters == {"Gamma": 10, "gamma": Fraction(3, 10), "tau": Fraction(1, 5)}
    assert quad.config is None and "paper" in quad.config_names
    assert quad.network_path == MODELS / "quad1d" / "network.json"
    assert quad.folder == MODELS / "quad1d"
    lo, hi = quad.workspace
    np.testing.assert_array_equal(lo, [-3.2, -2.3, -1.6])
    np.testing.assert_array_equal(hi, [3.2, 2.3, 1.6])
    assert quad.workspace_exact[1] == (Fraction(16, 5), Fraction(23, 10), Fraction(8, 5))
    assert air.workspace_exact == ((Fraction(-3491, 10000), -5), (Fraction(3491, 10000), 5))
    for arr in (quad.A, quad.B, lo, hi):
        with pytest.raises(ValueError):
            arr[0] = 1.0
    np.testing.assert_array_equal(quad.A, [[0, 1, 0], [0, 0, 1], [0, 0, 0]])
    np.testing.assert_array_equal(quad.B, [[0], [0], [1]])
    np.testing.assert_array_equal(air.A, [[0, 1], [0, 0]])
    assert isinstance(quad.gain_presets, type(air.gain_presets))


def test_paper_config(quad):
    paper = load_model("quad1d", config="paper")
    assert paper.config == "paper"
    assert paper.network_path.name == "network_paper.json"
    assert paper.workspace_exact == (
        (Fraction(-3, 2), Fraction(-11, 10), Fraction(-3, 4)),
        (Fraction(3, 2), Fraction(11, 10), Fraction(3, 4)),
    )
    with pytest.raises(InputError, match=r"model.toml: configs: unknown configuration 'nope' \(available: paper, tight\)"):
        load_model("quad1d", config="nope")


def test_default_workspace_contains_the_exact_constraint_ellipsoid_box(quad):
    """The default box exceeds the reach of the largest exact-constraint ellipsoid (paper's P)."""
    lo, hi = quad.workspace_exact
    assert all(h >= r for h, r in zip(hi, (Fraction("3.03"), Fraction("2.16"), Fraction("1.51"))))
    assert all(l == -h for l, h in zip(lo, hi))


def test_phi_u_is_the_papers_formula(quad, air):
    rng = np.random.default_rng(3)
    Z = rng.uniform(-1, 1, (20, 3))
    V = rng.uniform(-1, 1, 20)
    G, g, tau = 10.0, 0.3, 0.2
    nu = (Z[:, 2] + g * Z[:, 1]) / G
    ref = tau * (V + g * Z[:, 2]) / (G * np.sqrt(1 - nu**2)) + np.arcsin(nu)
    np.testing.assert_allclose(quad.phi_u(Z, V), ref, rtol=1e-14)
    Z2 = rng.uniform(-0.3, 0.3, (20, 2))
    L = 2.5e5 + 8.6e6 * Z2[:, 0] + 4.35e7 * Z2[:, 0] ** 3
    ref2 = (V * 4.5e6 / np.cos(Z2[:, 0]) + 4 * L) / 42
    np.testing.assert_allclose(air.phi_u(Z2, V), ref2, rtol=1e-13)
    np.testing.assert_allclose(air.target(np.column_stack([Z2[:, 0], V])), ref2 / 1e5, rtol=1e-13)


# ---- consistency of the flat maps on random states ------------------------------------------
def _jacobian_check(model: FlatModel, X: np.ndarray, V: np.ndarray) -> None:
    Z = model.phi_x_inv(X)
    U = model.phi_u(Z, V)
    J = model.phi_x_inv_jacobian(X)
    lhs = np.einsum("nij,nj->ni", J, model.f(X) + model.g(X) * U[:, None])
    rhs = Z @ model.A.T + V[:, None] * model.B[:, 0]
    np.testing.assert_allclose(lhs, rhs, rtol=1e-9, atol=1e-9)


@given(
    st.lists(st.floats(-5, 5), min_size=2, max_size=2),
    st.floats(-1.2, 1.2),
    st.floats(-3, 3),
)
def test_quad1d_consistency_on_random_states(x12, x3, v):
    quad = load_model("quad1d", check=False)
    X = np.array([[x12[0], x12[1], x3]])
    np.testing.assert_allclose(quad.phi_x(quad.phi_x_inv(X)), X, rtol=1e-12, atol=1e-12)
    _jacobian_check(quad, X, np.array([v]))


@given(st.floats(-0.5, 0.5), st.floats(-3, 3), st.floats(-10, 10))
def test_aircraft_consistency_on_random_states(x1, x2, v):
    air = load_model("aircraft", check=False)
    X = np.array([[x1, x2]])
    np.testing.assert_allclose(air.phi_x(air.phi_x_inv(X)), X, rtol=1e-12, atol=1e-12)
    _jacobian_check(air, X, np.array([v]))


@pytest.mark.parametrize("name", ["quad1d", "aircraft"])
def test_consistency_in_flat_coordinates(name):
    model = load_model(name)
    rng = np.random.default_rng(4)
    lo, hi = model.workspace
    box = dict(zip(model.network_inputs, zip(lo, hi)))
    Z = np.column_stack([rng.uniform(*box.get(z, (-2, 2)), 200) for z in model.flat_names])
    V = rng.uniform(*box["v"], 200)
    np.testing.assert_allclose(model.phi_x_inv(model.phi_x(Z)), Z, rtol=1e-12, atol=1e-12)
    _jacobian_check(model, model.phi_x(Z), V)
    assert np.max(flatness_residual(model, Z, V)) < 1e-12


def test_jacobian_matches_finite_differences(quad, air):
    rng = np.random.default_rng(5)
    for model, X in ((quad, rng.uniform(-1, 1, (5, 3))), (air, rng.uniform(-0.3, 0.3, (5, 2)))):
        J = model.phi_x_inv_jacobian(X)
        h = 1e-6
        for j in range(model.n):
            E = np.zeros(model.n)
            E[j] = h
            fd = (model.phi_x_inv(X + E) - model.phi_x_inv(X - E)) / (2 * h)
            np.testing.assert_allclose(J[:, :, j], fd, rtol=1e-7, atol=1e-7)


def test_target_gradient_matches_finite_differences(quad, air):
    rng = np.random.default_rng(6)
    for model in (quad, air):
        lo, hi = model.workspace
        X = rng.uniform(lo, hi, (8, len(lo)))
        G = model.target_gradient(X)
        for k in range(len(lo)):
            h = 1e-6 * (hi[k] - lo[k])
            E = np.zeros(len(lo))
            E[k] = h
            fd = (model.target(X + E) - model.target(X - E)) / (2 * h)
            np.testing.assert_allclose(G[:, k], fd, rtol=1e-6, atol=1e-8)


CORRUPT_PHI_U = "tau*(v + gamma*z3)/(Gamma*sqrt(1 - nu**2)) + asin(nu) + gamma**2*z2/Gamma"


def test_corrupted_phi_u_fails_the_flatness_check(quad, tmp_path):
    d = quad.to_dict()
    d["maps"]["phi_u"] = CORRUPT_PHI_U
    del d["phi_u_expanded"]
    bad = FlatModel.from_dict(d, check=False)
    rng = np.random.default_rng(7)
    Z = rng.uniform(-1, 1, (10, 3))
    V = rng.uniform(-1, 1, 10)
    assert np.min(flatness_residual(bad, Z, V)) > 1e-4
    with pytest.raises(IllPosedError, match=r"system: maps: phi_x, phi_x_inv, phi_u do not linearize the dynamics"):
        validate_model(bad)
    folder = write_model(
        tmp_path, QUAD, ('phi_u = "tau*(v + gamma*z3)/(Gamma*sqrt(1 - nu**2)) + asin(nu)"', f'phi_u = "{CORRUPT_PHI_U}"')
    )
    with pytest.raises(IllPosedError, match=r"model.toml: maps: .* do not linearize .*relative residual"):
        load_model(folder)


def test_wrong_dynamics_fail_the_flatness_check(tmp_path):
    folder = write_model(tmp_path, QUAD, ('"-x3/tau"', '"-x3/tau + 0.01*x2"'))
    with pytest.raises(IllPosedError, match="do not linearize"):
        load_model(folder)


# ---- evaluators of the model agree -----------------------------------------------------------
@pytest.mark.parametrize("name", ["quad1d", "aircraft"])
def test_target_numpy_interval_torch_agree(name):
    import torch

    model = load_model(name)
    lo, hi = model.workspace
    rng = np.random.default_rng(8)
    X = rng.uniform(lo, hi, (300, len(lo)))
    vals = model.target(X)
    elo, ehi = model.target_arb(lo, hi)
    assert np.all(elo <= vals) and np.all(vals <= ehi)
    for x, val in zip(X[:20], vals[:20]):
        I = model.target_interval(x, x)
        tol = 1e-12 * (1 + abs(val))
        assert I.bounds()[0] - tol <= val <= I.bounds()[1] + tol
        ball = model.target_ball(x, x)
        assert abs(float(ball.mid()) - val) <= tol
    # sub-boxes: enclosures contain the values sampled inside them
    mid = (lo + hi) / 2
    sub_lo, sub_hi = mid, hi
    inside = rng.uniform(sub_lo, sub_hi, (50, len(lo)))
    slo, shi = model.target_arb(sub_lo, sub_hi)
    sv = model.target(inside)
    assert np.all(slo <= sv) and np.all(sv <= shi)
    t = model.target_torch(torch.tensor(X, dtype=torch.float64))
    np.testing.assert_allclose(t.numpy(), vals, rtol=1e-13, atol=1e-13)
    grads = model.target_gradient_interval(sub_lo, sub_hi)
    G = model.target_gradient(inside)
    for k, I in enumerate(grads):
        a, b = I.bounds()
        assert np.all(a - 1e-12 <= G[:, k]) and np.all(G[:, k] <= b + 1e-12)


def test_target_interval_is_tight_for_quad1d(quad):
    _, hi = quad.target_arb(*quad.workspace)
    corner = quad.target(np.array([quad.workspace[1]]))[0]
    assert 0 <= hi - corner < 1e-12  # phi_u is increasing in every network input on this box


def test_target_interval_domain_error(quad):
    with pytest.raises(DomainError, match="sqrt|asin"):
        quad.target_arb([0, 9.5, 0], [1, 11, 0.1])


def test_shapes_and_dimension_errors(quad):
    assert np.ndim(quad.phi_u([0.0, 0.1, 0.2], 0.3)) == 0
    assert quad.phi_x(np.zeros(3)).shape == (3,)
    assert quad.f(np.zeros((4, 3))).shape == (4, 3)
    assert quad.g(np.zeros((4, 3))).tolist() == [[0, 0, 5.0]] * 4
    assert quad.target(np.zeros((2, 3))).shape == (2,)
    with pytest.raises(DimensionError, match="network input: expected shape \\*x3, found 2x2"):
        quad.target(np.zeros((2, 2)))
    with pytest.raises(DimensionError, match="Z: expected shape \\*x3"):
        quad.phi_x(np.zeros((2, 4)))
    with pytest.raises(DimensionError, match="box: expected 3 lower and upper bounds"):
        quad.target_arb([0, 0], [1, 1])
    with pytest.raises(DomainError, match=r"models/quad1d/model.toml: phi_u: .*(sqrt|asin).*at point index \(1,\)"):
        quad.phi_u(np.array([[0, 0, 0], [0, 0, 12.0]]), np.zeros(2))


# ---- serialisation ---------------------------------------------------------------------------
@pytest.mark.parametrize("name, config", [("quad1d", None), ("quad1d", "paper"), ("aircraft", None)])
def test_to_dict_from_dict_round_trip(name, config):
    model = load_model(name, config=config)
    d = model.to_dict()
    d2 = json.loads(json.dumps(d))
    back = FlatModel.from_dict(d2)
    assert back.to_dict() == d
    assert back.config == config
    assert back.phi_u_expr == model.phi_u_expr
    assert back.workspace_exact == model.workspace_exact
    assert parse(d["phi_u_expanded"], model.network_inputs) == model.phi_u_expr
    assert d["parameters"]["gamma" if name == "quad1d" else "l3"] in ("0.3", "43500000")


def test_from_dict_rejects_tampering(quad):
    d = quad.to_dict()
    d["parameters"]["gamma"] = "0.31"
    with pytest.raises(InputError, match="system: phi_u_expanded: does not match maps.phi_u"):
        FlatModel.from_dict(d)
    d = quad.to_dict()
    d["u_bar"] = 0.1745
    with pytest.raises(InputError, match="system: u_bar: expected a decimal string, found the binary float 0.1745"):
        FlatModel.from_dict(d)
    with pytest.raises(InputError, match="system: expected an object"):
        FlatModel.from_dict([])  # type: ignore[arg-type]
    d = quad.to_dict()
    d["config"] = 3
    with pytest.raises(InputError, match="system: config: expected a string or null"):
        FlatModel.from_dict(d)


# ---- validation errors of model files ----------------------------------------------------------
@pytest.mark.parametrize(
    "replacements, error, match",
    [
        ((('gamma = "0.3"', "gamma = true"),), InputError, r"parameters.gamma: expected a decimal string, found bool"),
        ((('gamma = "0.3"', 'gamma = "0.3x"'),), InputError, r"parameters.gamma: expected a decimal string .* found '0.3x'"),
        ((('gamma = "0.3"', 'gamma = [1]'),), InputError, r"parameters.gamma: expected a decimal string, found list"),
        ((('gamma = "0.3"', 'gamma = "1/0"'),), InputError, r"parameters.gamma: zero denominator"),
        ((('gamma = "0.3"', 'gamma = nan'),), InputError, r"parameters.gamma: expected a finite decimal"),
        ((('gamma = "0.3"', 'sin = "0.3"\ngamma = "0.3"'),), InputError, r"parameters: 'sin' is not a valid name \(a function"),
        ((('gamma = "0.3"', 'x1 = "0.3"\ngamma = "0.3"'),), InputError, r"parameters: name 'x1' is already used as states"),
        ((('+ asin(nu)"', '+ asin(nu) + foo"'),), InputError, r"maps.phi_u: unknown name 'foo'"),
        ((('+ asin(nu)"', '+ asin(nu) % 2"'),), InputError, r"maps.phi_u: operator '%' is not allowed"),
        ((('+ asin(nu)"', '+ asin(nu) + 0*z1"'),), InputError, r"network_inputs: phi_u depends on z1, which is not a network input"),
        ((('+ asin(nu)"', '+ asin(nu) + 0*x1"'),), InputError, r"maps.phi_u: unknown name 'x1'"),
        ((('nu = "(z3 + gamma*z2)/Gamma"', 'nu = "(z3 + gamma*z2)/Gamma + 0*x2"'),), InputError,
         r"maps.phi_x\[2\]: depends on 'x2' through a definition; allowed variables here: z1, z2, z3"),
        ((('nu = "(z3 + gamma*z2)/Gamma"', 'nu = "(z3 + gamma*z2)/Gamma + 0*mu"\nmu = "nu"'),), InputError,
         r"definitions: cyclic definitions"),
        ((('g = ["0", "0", "1/tau"]', 'g = ["0", "1/tau"]'),), DimensionError, r"dynamics.g: expected 3 expressions \(one per state\), found 2"),
        ((('g = ["0", "0", "1/tau"]', 'g = ["0", "0", 5]'),), InputError, r"dynamics.g\[2\]: expected an expression string, found int"),
        ((('flat = ["z1", "z2", "z3"]', 'flat = ["y1", "y2", "y3"]'),), InputError, r"flat: expected \['z1', 'z2', 'z3'\]"),
        ((('network_inputs = ["z2", "z3", "v"]', 'network_inputs = ["z3", "z2", "v"]'),), InputError,
         r"network_inputs: expected distinct names in the order"),
        ((('network_inputs = ["z2", "z3", "v"]', 'network_inputs = ["z2", "z3", "w"]'),), InputError,
         r"network_inputs: unknown name 'w'"),
        ((('z2 = ["-3.2", "3.2"]', 'z2 = ["0.5", "3.2"]'),), IllPosedError, r"workspace.z2: the workspace must contain the origin"),
        ((('z2 = ["-3.2", "3.2"]', 'z2 = ["3.2", "-3.2"]'),), IllPosedError, r"workspace.z2: lower bound 3.2 exceeds upper bound -3.2"),
        ((('z2 = ["-3.2", "3.2"]', 'z2 = ["-3.2"]'),), InputError, r"workspace.z2: expected \[lower, upper\]"),
        ((('z2 = ["-3.2", "3.2"]\n', ''),), InputError, r"workspace: missing bounds for network input 'z2'"),
        ((('z2 = ["-3.2", "3.2"]', 'z2 = ["-3.2", "3.2"]\nz1 = ["-1", "1"]'),), InputError, r"workspace: 'z1' is not a network input"),
        ((('u_bar = "0.1745"', 'u_bar = "-0.1745"'),), IllPosedError, r"u_bar: expected a positive number"),
        ((('u_e = "0"', 'u_e = "0.1"'),), IllPosedError, r"u_e: x_e = phi_x\(0\), u_e = 0.1 is not an equilibrium"),
        ((('u_e = "0"', 'u_e = "sin(tau)"'),), InputError, r"u_e: expected an exact rational expression of the parameters"),
        ((('u_e = "0"', 'u_e = "0"\ncolour = "red"'),), InputError, r"model.toml: unknown key 'colour'"),
        ((('\n[dynamics]\n', '\n[dynamics]\nh = []\n'),), InputError, r"dynamics: unknown key 'h' \(expected one of: f, g\)"),
        ((('name = "quad1d"', 'name = "quad1d'),), InputError, r"model.toml: invalid TOML"),
        ((('name = "quad1d"\n', ''),), InputError, r"model.toml: missing key 'name'"),
        ((('\n[maps]\n', '\n[mapz]\n'),), InputError, r"unknown key 'mapz'"),
        ((('network = "network_paper.json"', 'network = "network_paper.json"\nlevel = 3'),), InputError,
         r"configs.paper: unknown key 'level'"),
        ((('v = ["-0.75", "0.75"]', 'v = ["0.1", "0.75"]'),), IllPosedError, r"configs.paper.workspace.v: the workspace must contain"),
    ],
)
def test_model_file_errors(tmp_path, replacements, error, match):
    folder = write_model(tmp_path, QUAD, *replacements)
    with pytest.raises(error, match=match) as info:
        load_model(folder)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith((str(folder / "model.toml"), "models/"))


def test_unquoted_toml_floats_are_read_exactly(tmp_path):
    folder = write_model(tmp_path, QUAD, ('gamma = "0.3"', "gamma = 0.3"), ('u_bar = "0.1745"', "u_bar = 0.1745"))
    m = load_model(folder)
    assert m.parameters["gamma"] == Fraction(3, 10) and m.u_bar_exact == Fraction(1745, 10000)


def test_workspace_where_nu_reaches_one_is_rejected_at_load(tmp_path):
    folder = write_model(tmp_path, QUAD, ('z3 = ["-2.3", "2.3"]', 'z3 = ["-12", "12"]'))
    with pytest.raises(DomainError, match=r"model.toml: workspace: phi_u undefined at point \(.*\): .*(sqrt|asin)") as info:
        load_model(folder)
    assert "\n" not in str(info.value)
    folder = write_model(tmp_path, QUAD, ('z3 = ["-1.1", "1.1"]', 'z3 = ["-9.9", "9.9"]'), name="m2")
    load_model(folder)  # the default config is fine
    with pytest.raises(DomainError, match=r"configs.paper.workspace: phi_u (undefined|could not be proven)"):
        load_model(folder, config="paper")


def test_aircraft_workspace_beyond_the_pole_of_sec(tmp_path):
    folder = write_model(tmp_path, AIR, ('z1 = ["-0.3491", "0.3491"]', 'z1 = ["-0.3491", "1.6"]'))
    with pytest.raises(DomainError, match=r"workspace: phi_u (undefined|could not be proven).*sec"):
        load_model(folder)


def test_aircraft_wrong_equilibrium_input(tmp_path):
    folder = write_model(tmp_path, AIR, ('u_e = "d1*l0/d2"', 'u_e = "d1*l0/d2 + 1"'))
    with pytest.raises(IllPosedError, match=r"u_e: phi_u\(0, 0\) lies in .* not equal to u_e|u_e: .* is not an equilibrium"):
        load_model(folder)


def test_gain_presets_from_model_and_gains_file(tmp_path):
    folder = write_model(tmp_path, AIR, ('\n[workspace]\n', '\n[gains.mine]\nkappa = 0.5\nK = [-1, -2]\n\n[workspace]\n'))
    (folder / "gains.toml").write_text('default = "mine"\n[gains.other]\nkind = "lmi"\nkappa = 0.1\n')
    m = load_model(folder)
    assert m.gain_presets["mine"] == {"kappa": Decimal("0.5"), "K": [-1, -2]}
    assert m.gain_presets["other"]["kind"] == "lmi"
    assert m.gains_path == folder / "gains.toml"
    (folder / "gains.toml").write_text('[gains.mine]\nkappa = 0.1\n')
    with pytest.raises(InputError, match=r"gains.toml: gains.mine: preset defined twice"):
        load_model(folder)


def test_resolution_of_names_and_paths(tmp_path):
    folder = write_model(tmp_path, AIR)
    assert load_model(folder / "model.toml").name == "aircraft"
    assert load_model(str(folder)).folder == folder
    with pytest.raises(InputError, match=r"model: unknown model 'nosuch' \(shipped: .*quad1d"):
        load_model("nosuch")
    with pytest.raises(InputError, match="no such model folder"):
        load_model(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="the folder has no model.toml"):
        load_model(tmp_path / "empty")


# ---- check_defined_on -----------------------------------------------------------------------
def test_check_defined_on_paths(quad):
    assert check_defined_on(quad, *quad.workspace_exact) == 1
    assert check_defined_on(quad, [-3.2, -2.3, -1.6], ["3.2", "2.3", "1.6"]) == 1
    with pytest.raises(DomainError, match=r"phi_u undefined at point \(z2=.*, z3=.*, v=.*\)"):
        check_defined_on(quad, [0, 0, 0], [0, 30, 0])
    x = ("x",)
    with pytest.raises(DomainError, match=r"expression could not be proven defined on the box within 50 boxes"):
        check_expr_defined_on(parse("1/sqrt(x)", x), x, [0], [1], max_boxes=50)
    with pytest.raises(DomainError, match=r"f undefined at point \(x=1.5\)"):
        check_expr_defined_on(parse("asin(x)", x), x, [0], [3], label="f")
    with pytest.raises(DomainError, match=r"could not be proven defined at point \(x=0.1\)"):
        check_expr_defined_on(parse("1/(x - 0.1)", x), x, ["0.1"], ["0.1"])
    # bisection proves what one enclosure cannot: 1/(x*x - x + 1) has a dependency problem on [0, 2]
    assert check_expr_defined_on(parse("1/(x**2 - 2*x + 1.01)", x), x, [0], [2]) > 1
    with pytest.raises(DimensionError, match="box: expected 3 lower and upper bounds"):
        check_defined_on(quad, [0], [1])


def test_readme_of_expanded_expression(quad):
    """The certificate-facing phi_u string depends only on the network inputs and re-parses."""
    s = quad.to_dict()["phi_u_expanded"]
    assert "z1" not in s and "gamma" not in s
    assert to_string(parse(s, quad.network_inputs)) == s
    I = Interval.point(0)
    assert quad.target_interval([0, 0, 0], [0, 0, 0]).contains(0)
    assert I.contains(0)
