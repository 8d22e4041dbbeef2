"""`verify certify MODEL --method direct`: the certificate whose proof is a box tree on phi_u alone.

The genuine Quad1D certificate is accepted by the trusted kernel (and is byte-identical across
runs); each seeded fault that makes the claim false is rejected by the ``direct`` link (or the
``witnesses``/``structure`` link it belongs to); an edit that keeps the claim true (a lower level)
is accepted."""

from __future__ import annotations

import copy
import json
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from verify.check import CheckFailure, check_certificate, load_exact
from verify.certify.boxtree import decode_box_tree
from verify.certify.direct import certify_direct_model, direct_proof
from verify.errors import InputError
from verify.gains import load_gain
from verify.model import load_model

#: A coarse gap keeps the branch and bound to a few seconds (about 1400 leaves).
REL_TOL = 1e-2


def check(cert: dict[str, Any]) -> dict[str, Any]:
    return check_certificate(load_exact(json.dumps(cert)))


def rejected(cert: dict[str, Any], link: str, match: str | None = None) -> None:
    with pytest.raises(CheckFailure, match=match) as exc:
        check(cert)
    assert exc.value.link == link


@pytest.fixture(scope="module")
def cert() -> dict[str, Any]:
    out = certify_direct_model("quad1d", gain_name="paper_clf", rel_tol=REL_TOL)
    assert out.status.value == "verified", out.certificate.get("reason")
    return out.certificate


def leaf_positions(cert: dict[str, Any], kind: str) -> list[int]:
    return [i for i, t in enumerate(cert["proof"]["direct_tree"]) if isinstance(t, dict) and t["kind"] == kind]


def leaf_boxes(cert: dict[str, Any]) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """(position in direct_tree, lower, upper) of every leaf, in pre-order."""
    tree = cert["proof"]["direct_tree"]
    ints = [t if isinstance(t, int) else -1 for t in tree]
    root = cert["proof"]["direct_root"]
    lo, hi = (np.array([float(Fraction(x)) for x in root[k]]) for k in ("lower", "upper"))
    pos = [i for i, t in enumerate(ints) if t == -1]
    boxes = decode_box_tree(ints, lo, hi)
    return [(p, a, b) for p, a, b in zip(pos, boxes.lower, boxes.upper)]


# ------------------------------------------------------------------------------------------------
def test_genuine_certificate_is_accepted(cert: dict[str, Any]) -> None:
    res = check(cert)
    assert res == {"status": "verified", "checked": True, "method": "direct", "format": cert["format"],
                   "direct_leaves": cert["summary"]["leaves"]["total"], "system_test_points": 24}
    assert cert["method"] == "direct" and cert["network"] is None and cert["workspace"] is None
    assert cert["epsilon"] == "0" and cert["epsilon_lower"] is None
    level, upper = Fraction(cert["level"]), Fraction(cert["level_upper"]["value"])
    assert 0 < level < upper
    assert (upper - level) / upper <= REL_TOL * 1.001
    # the paper's P: the exact-constraint limit is about 1.760 (issue 3)
    assert float(upper) == pytest.approx(1.760, abs=2e-3)
    kinds = cert["summary"]["leaves"]
    assert kinds["inside"] + kinds["outside"] == kinds["total"] == len(leaf_positions(cert, "inside")) + len(
        leaf_positions(cert, "outside"))


def test_same_inputs_give_identical_certificates(cert: dict[str, Any]) -> None:
    again = certify_direct_model("quad1d", gain_name="paper_clf", rel_tol=REL_TOL).certificate
    assert json.dumps(again, sort_keys=True) == json.dumps(cert, sort_keys=True)


def test_lower_level_is_accepted(cert: dict[str, Any]) -> None:
    ok = copy.deepcopy(cert)
    ok["level"] = str(Fraction(cert["level"]) * Fraction(9, 10))
    assert check(ok)["status"] == "verified"


def test_level_above_the_refuted_level_is_rejected(cert: dict[str, Any]) -> None:
    bad = copy.deepcopy(cert)
    bad["level"] = str(Fraction(cert["level_upper"]["value"]) * Fraction(1001, 1000))
    rejected(bad, "direct", "tangent bound|direct_root")


def test_raised_level_with_the_same_tree_is_rejected_at_the_root(cert: dict[str, Any]) -> None:
    bad = copy.deepcopy(cert)
    bad["level"] = str(Fraction(cert["level"]) * 4)
    rejected(bad, "direct", "direct_root does not contain")


def test_root_box_too_small_is_rejected(cert: dict[str, Any]) -> None:
    bad = copy.deepcopy(cert)
    bad["proof"]["direct_root"]["upper"][1] = str(Fraction(cert["proof"]["direct_root"]["upper"][1]) / 2)
    rejected(bad, "direct", "along z2")


def test_inside_leaf_at_the_counterexample_is_rejected(cert: dict[str, Any]) -> None:
    """The leaf holding the refuting point is 'outside'; calling it 'inside' must fail."""
    z = np.array([float(Fraction(x)) for x in cert["level_upper"]["point"]])
    pos = [p for p, lo, hi in leaf_boxes(cert) if np.all(lo <= z) and np.all(z <= hi)]
    assert pos and all(cert["proof"]["direct_tree"][p]["kind"] == "outside" for p in pos)
    bad = copy.deepcopy(cert)
    bad["proof"]["direct_tree"][pos[0]] = {"kind": "inside"}
    rejected(bad, "direct", "inside leaf|undefined")


def test_every_outside_leaf_turned_inside_is_rejected(cert: dict[str, Any]) -> None:
    bad = copy.deepcopy(cert)
    for p in leaf_positions(cert, "outside"):
        bad["proof"]["direct_tree"][p] = {"kind": "inside"}
    rejected(bad, "direct", "inside leaf|undefined")


@pytest.mark.parametrize("kind", ["inside", "outside"])
def test_leaf_removed_is_rejected(cert: dict[str, Any], kind: str) -> None:
    bad = copy.deepcopy(cert)
    del bad["proof"]["direct_tree"][leaf_positions(cert, kind)[len(leaf_positions(cert, kind)) // 2]]
    rejected(bad, "direct")


def test_extra_entry_is_rejected(cert: dict[str, Any]) -> None:
    bad = copy.deepcopy(cert)
    bad["proof"]["direct_tree"].append({"kind": "inside"})
    rejected(bad, "direct", "entries after the root box is tiled")


def test_changed_z0_is_rejected(cert: dict[str, Any]) -> None:
    bad = copy.deepcopy(cert)
    p = leaf_positions(cert, "outside")[0]
    bad["proof"]["direct_tree"][p]["z0"] = ["0", "0", "0"]  # tangent bound 0 over any box
    rejected(bad, "direct", "tangent bound")


def test_bad_leaf_kind_is_rejected(cert: dict[str, Any]) -> None:
    bad = copy.deepcopy(cert)
    bad["proof"]["direct_tree"][leaf_positions(cert, "inside")[0]] = {"kind": "maybe"}
    rejected(bad, "direct", "expected a split dimension")


def test_witness_that_does_not_violate_is_rejected(cert: dict[str, Any]) -> None:
    bad = copy.deepcopy(cert)
    bad["level_upper"]["point"] = ["0", "0", "0"]
    rejected(bad, "witnesses", "does not violate")


def test_nonzero_epsilon_and_refuted_status_are_rejected(cert: dict[str, Any]) -> None:
    bad = copy.deepcopy(cert)
    bad["epsilon"] = "0.001"
    rejected(bad, "structure", "epsilon 0")
    bad = copy.deepcopy(cert)
    bad["status"] = "refuted"
    rejected(bad, "structure", "counterexample: present exactly when")
    bad["counterexample"] = {"kind": "inclusion", "point": ["0", "0", "0"]}
    rejected(bad, "structure", "verified or inconclusive")


def test_changed_gain_fails_the_decay_check(cert: dict[str, Any]) -> None:
    bad = copy.deepcopy(cert)
    bad["K"] = ["0.394", "0.797", "1.29"]  # positive feedback: A + BK unstable
    rejected(bad, "gain", "decay")


def test_inconclusive_has_nothing_to_check(cert: dict[str, Any]) -> None:
    out = copy.deepcopy(cert)
    out["status"] = "inconclusive"
    assert check(out) == {"status": "inconclusive", "checked": False, "format": out["format"]}


def test_direct_proof_refuses_a_level_its_tree_does_not_prove(cert: dict[str, Any]) -> None:
    model = load_model("quad1d")
    assert model.folder is not None
    gain = load_gain(model.folder, "paper_clf", model.A, model.B)
    ints = [t if isinstance(t, int) else -1 for t in cert["proof"]["direct_tree"]]
    kinds = [t["kind"] for t in cert["proof"]["direct_tree"] if isinstance(t, dict)]
    root = cert["proof"]["direct_root"]
    lo, hi = (np.array([float(Fraction(x)) for x in root[k]]) for k in ("lower", "upper"))
    assert direct_proof(gain, Fraction(cert["level"]), ints, kinds, lo, hi) == cert["proof"]["direct_tree"]
    with pytest.raises(InputError, match="meets E"):
        direct_proof(gain, Fraction(cert["level_upper"]["value"]) * 2, ints, kinds, lo, hi)


def test_box_budget_from_the_command_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``--max-boxes``: a smaller budget gives a valid, looser certificate that records its budget and says
    so; the flag is refused on the network route; the API takes it as ``max_boxes``."""
    import json as _json

    from verify.cli.app import main as _main

    out = tmp_path / "d.json"
    assert _main(["certify", "quad1d", "--method", "direct", "--max-boxes", "300", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "exceeds rel_tol" in text and "STATUS: VERIFIED" in text
    cert = _json.loads(out.read_text())
    assert cert["summary"]["max_boxes"] == 300 and cert["summary"]["boxes"] <= 300 + 64
    shipped = _json.loads((Path(__file__).resolve().parents[2] / "proofs" / "quad1d_direct.json").read_text())
    assert "max_boxes" not in shipped["summary"]
    from fractions import Fraction as _F

    assert _F(cert["level"]) < _F(shipped["level"])
    assert _main(["certify", "quad1d", "--max-boxes", "300"]) == 2
    assert "--max-boxes: applies to --method direct only" in capsys.readouterr().err
    from verify.api import certify as _certify

    with pytest.raises(InputError):
        _certify("quad1d", max_boxes=300)
