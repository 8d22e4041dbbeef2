"""Fault injection: the trusted kernel never accepts a false claim.

Each test perturbs a genuine certificate so that its claim is false and checks that the kernel
rejects it by re-checking the mathematics (no hashes, no signatures). Edits that keep the claim
true (a lower level) may be accepted. Timeouts give "inconclusive", never "verified".
"""

from __future__ import annotations

import copy
import json
from fractions import Fraction
from pathlib import Path
from typing import Any

import pytest

from verify.check import CheckFailure, check_certificate, load_exact
from verify.cli.app import main
from verify.certify.pipeline import certify_model


def check(cert: dict[str, Any]) -> dict[str, Any]:
    return check_certificate(load_exact(json.dumps(cert)))


@pytest.fixture(scope="module")
def network_bound() -> dict[str, Any]:
    """Quad1D default configuration: the level is set by the network constraint."""
    out = certify_model("quad1d", gain_name="paper_clf", epsilon_target_ratio=1.2)
    assert out.status.value == "verified", out.certificate.get("reason")
    assert out.certificate["summary"]["active_piece"]["kind"] == "network"
    return out.certificate


@pytest.fixture(scope="module")
def face_bound() -> dict[str, Any]:
    """Quad1D `paper` configuration: the level is the workspace cap of the face z2 = 1.5."""
    out = certify_model("quad1d", config="paper", gain_name="paper_clf")
    assert out.status.value == "verified", out.certificate.get("reason")
    return out.certificate


def test_genuine_certificates_pass(network_bound: dict[str, Any], face_bound: dict[str, Any]) -> None:
    for cert in (network_bound, face_bound):
        res = check(cert)
        assert res["status"] == "verified" and res["checked"]
    assert float(Fraction(face_bound["level"])) == pytest.approx(0.43298, abs=1e-5)
    assert face_bound["summary"]["active_piece"] == {"kind": "workspace", "input": "z2", "side": "upper", "value": 1.5}


def test_level_above_the_true_maximum_is_rejected(network_bound: dict[str, Any], face_bound: dict[str, Any]) -> None:
    for cert, link in ((network_bound, "inclusion"), (face_bound, "faces")):
        bad = copy.deepcopy(cert)
        bad["level"] = str(Fraction(cert["level_upper"]["value"]) * Fraction(1001, 1000))
        with pytest.raises(CheckFailure) as exc:
            check(bad)
        assert exc.value.link == link


def test_lower_level_keeps_the_claim_true(network_bound: dict[str, Any]) -> None:
    ok = copy.deepcopy(network_bound)
    ok["level"] = str(Fraction(network_bound["level"]) / 2)
    assert check(ok)["status"] == "verified"


def test_epsilon_below_the_witness_is_rejected(network_bound: dict[str, Any]) -> None:
    bad = copy.deepcopy(network_bound)
    bad["epsilon"] = str(Fraction(network_bound["epsilon_lower"]["value"]) * Fraction(99, 100))
    with pytest.raises(CheckFailure) as exc:
        check(bad)
    assert exc.value.link == "epsilon"


@pytest.mark.parametrize("where", ["first", "middle", "last"])
def test_epsilon_tree_with_a_leaf_removed_is_rejected(network_bound: dict[str, Any], where: str) -> None:
    bad = copy.deepcopy(network_bound)
    tree = bad["proof"]["epsilon_tree"]
    leaves = [i for i, t in enumerate(tree) if t == -1]
    i = {"first": leaves[0], "middle": leaves[len(leaves) // 2], "last": leaves[-1]}[where]
    del tree[i]
    with pytest.raises(CheckFailure) as exc:
        check(bad)
    assert exc.value.link == "epsilon"


def test_epsilon_tree_with_a_split_removed_is_rejected(network_bound: dict[str, Any]) -> None:
    bad = copy.deepcopy(network_bound)
    tree = bad["proof"]["epsilon_tree"]
    tree[tree.index(-1) - 1] = -1  # a split becomes a leaf: the pre-order no longer tiles the box
    with pytest.raises(CheckFailure):
        check(bad)


def test_inclusion_tree_with_a_leaf_removed_is_rejected(network_bound: dict[str, Any]) -> None:
    bad = copy.deepcopy(network_bound)
    nodes = bad["proof"]["inclusion_tree"]
    leaf = next(i for i, nd in enumerate(nodes) if "split" not in nd)
    del nodes[leaf]
    with pytest.raises(CheckFailure) as exc:
        check(bad)
    assert exc.value.link == "inclusion"


def test_changed_multiplier_is_rejected(network_bound: dict[str, Any]) -> None:
    bad = copy.deepcopy(network_bound)
    nodes = bad["proof"]["inclusion_tree"]
    # the full leaf whose bound is closest to the level: scaling its multipliers breaks it
    full = [nd for nd in nodes if "y+" in nd]
    assert full
    for nd in full:
        for key in ("y+", "y-"):
            nd[key] = [3 * v for v in nd[key]]
    with pytest.raises(CheckFailure) as exc:
        check(bad)
    assert exc.value.link == "inclusion"
    bad2 = copy.deepcopy(network_bound)
    nd = next(nd for nd in bad2["proof"]["inclusion_tree"] if "y+" in nd)
    nd["y+"][0] = -1.0
    with pytest.raises(CheckFailure, match="non-negative"):
        check(bad2)


def test_changed_network_weight_is_rejected(network_bound: dict[str, Any]) -> None:
    bad = copy.deepcopy(network_bound)
    bad["network"]["layers"][-1]["bias"][0] += 0.05
    with pytest.raises(CheckFailure) as exc:
        check(bad)
    assert exc.value.link in ("epsilon", "inclusion")


def test_decay_and_definiteness_faults_are_rejected(network_bound: dict[str, Any]) -> None:
    bad = copy.deepcopy(network_bound)
    bad["kappa"] = "0.2"  # the paper's P certifies kappa up to about 0.138
    with pytest.raises(CheckFailure, match="decay condition fails"):
        check(bad)
    bad = copy.deepcopy(network_bound)
    bad["P"][1][1] = "0.1"  # no longer positive definite
    with pytest.raises(CheckFailure, match="not positive definite"):
        check(bad)
    bad = copy.deepcopy(network_bound)
    bad["P"][0][1] = "0.308"
    with pytest.raises(CheckFailure, match="not symmetric"):
        check(bad)


def test_false_witnesses_are_rejected(network_bound: dict[str, Any]) -> None:
    bad = copy.deepcopy(network_bound)
    bad["epsilon_lower"]["value"] = str(Fraction(network_bound["epsilon_lower"]["value"]) * 2)
    with pytest.raises(CheckFailure) as exc:
        check(bad)
    assert exc.value.link in ("witnesses", "epsilon")
    bad = copy.deepcopy(network_bound)
    bad["level_upper"]["point"] = ["0", "0", "0"]
    with pytest.raises(CheckFailure, match="level_upper"):
        check(bad)


def test_shrunken_big_m_is_caught(monkeypatch: pytest.MonkeyPatch, network_bound: dict[str, Any]) -> None:
    """A big-M below the true pre-activation bound cuts feasible points off the MIQP, which then
    overstates the level: the two methods disagree, and a certificate at that level fails."""
    import numpy as np

    import verify.level.miqp as level_mod
    from verify.gains import load_gain
    from verify.level import LevelProblem, level_miqp, level_qp
    from verify.model import load_model
    from verify.network import load_network

    m = load_model("quad1d")
    net = load_network(m.network_path)
    g = load_gain(m.folder, "paper_clf", m.A, m.B)
    lo, hi = m.workspace
    pb = LevelProblem(network=net, lower=lo, upper=hi, A=m.A, B=m.B, K=g.K, P=g.P, kappa=g.kappa,
                      epsilon=float(Fraction(network_bound["epsilon"])), u_bar=m.u_bar, u_scale=m.u_scale)
    true = level_qp(pb).level
    real = level_mod.layer_bounds

    def shrunk(problem: Any, cap: float) -> Any:
        return [(0.3 * l, 0.3 * u) for l, u in real(problem, cap)]

    monkeypatch.setattr(level_mod, "layer_bounds", shrunk)
    wrong = level_miqp(pb).level
    assert wrong > true * (1 + 1e-6)
    bad = copy.deepcopy(network_bound)
    bad["level"] = repr(wrong)
    with pytest.raises(CheckFailure):
        check(bad)
    assert np.isfinite(wrong)


def test_tiny_time_limit_is_inconclusive() -> None:
    out = certify_model("quad1d", gain_name="paper_clf", time_limit=1e-4)
    assert out.status.value == "inconclusive"
    assert out.certificate["status"] == "inconclusive" and out.certificate["reason"]
    assert check(out.certificate)["status"] == "inconclusive"


def test_same_inputs_give_a_byte_identical_certificate(face_bound: dict[str, Any]) -> None:
    again = certify_model("quad1d", config="paper", gain_name="paper_clf").certificate
    assert json.dumps(again, sort_keys=True) == json.dumps(face_bound, sort_keys=True)


def test_refutation_certificates(face_bound: dict[str, Any]) -> None:
    ref = copy.deepcopy(face_bound)
    ref["status"] = "refuted"
    ref["epsilon"] = str(Fraction(face_bound["epsilon_lower"]["value"]) / 2)
    ref["counterexample"] = {"kind": "epsilon", "point": face_bound["epsilon_lower"]["point"]}
    assert check(ref)["status"] == "refuted"
    ref["epsilon"] = face_bound["epsilon"]  # now the point does not exceed epsilon
    with pytest.raises(CheckFailure, match="does not exceed"):
        check(ref)


def test_cli_check_exit_codes(tmp_path: Path, face_bound: dict[str, Any], capsys: pytest.CaptureFixture[str]) -> None:
    good = tmp_path / "good.json"
    good.write_text(json.dumps(face_bound))
    assert main(["check", str(good)]) == 0
    bad = copy.deepcopy(face_bound)
    bad["P"][1][1] = "0.1"
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    assert main(["check", str(tmp_path / "bad.json")]) == 1
    inc = copy.deepcopy(face_bound)
    inc["status"] = "inconclusive"
    (tmp_path / "inc.json").write_text(json.dumps(inc))
    assert main(["check", str(tmp_path / "inc.json")]) == 3
    (tmp_path / "broken.json").write_text("{")
    assert main(["check", str(tmp_path / "broken.json")]) == 2
    shape = copy.deepcopy(face_bound)
    shape["K"] = ["1", "2"]
    (tmp_path / "shape.json").write_text(json.dumps(shape))
    assert main(["check", str(tmp_path / "shape.json")]) == 2
    capsys.readouterr()
