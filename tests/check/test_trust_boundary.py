"""Issue 9: the kernel's trust boundary. Each test reproduces one defect of the first kernel
(each fails against it) and checks the fix: the claim at level 0, fields the claim depends on,
duplicated values, unknown fields, the limits that keep every check fast, duplicate JSON keys,
and that format-1 certificates keep checking.
"""

from __future__ import annotations

import copy
import json
import time
from fractions import Fraction
from pathlib import Path
from typing import Any

import pytest

from verify.check import CheckFailure, check_file, load_exact
from verify.check.kernel import check_error_bound
from verify.cli.app import main

from tests.check.helpers import check, rejects

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "proofs" / "quad1d_paper.json"  # the small shipped certificate (56 + 6 leaves)
FORMAT1 = ROOT / "proofs" / "format1" / "quad1d_paper.json"


@pytest.fixture(scope="module")
def paper() -> dict[str, Any]:
    cert = json.loads(PAPER.read_text())
    assert check(cert)["status"] == "verified"
    return cert


# ---------------------------------------------------------------- item 1: the level-0 claim ----
def _false_level_zero(cert: dict[str, Any]) -> dict[str, Any]:
    """The issue's reproduction: the output bias raised by 0.1 and epsilon raised so that the
    epsilon tree still holds, so N(0) violates |N| <= u_bar - epsilon; level 0, no level_upper,
    and an inclusion tree of one leaf with all-zero multipliers."""
    bad = copy.deepcopy(cert)
    bad["network"]["layers"][-1]["bias"][0] += 0.1
    bad["epsilon"] = str(Fraction(cert["epsilon"]) + Fraction("0.1001"))
    bad["level"], bad["level_upper"], bad["epsilon_lower"] = "0", None, None
    n_rows = 2 * len(cert["network"]["inputs"])
    bad["proof"]["inclusion_tree"] = [{"y": [0] * n_rows}]
    return bad


def test_false_level_zero_claim_is_rejected(paper: dict[str, Any]) -> None:
    bad = _false_level_zero(paper)
    # the epsilon tree really still holds and the origin really violates the tightened bound:
    from verify.check.kernel import Certificate

    c = Certificate(load_exact(json.dumps(bad)))
    assert c.check_epsilon() > 0
    assert abs(c.net.forward([Fraction(0)] * 3)) > c.beta
    rejects(bad, "bound", "level must be positive")


def test_tiny_positive_level_with_zero_multipliers_is_rejected(paper: dict[str, Any]) -> None:
    bad = _false_level_zero(paper)
    bad["level"] = "1e-30"
    rejects(bad, "bound", "origin violates")
    # with the network repaired at the origin, the zero-multiplier leaf proves nothing above 0
    ok_origin = copy.deepcopy(paper)
    ok_origin["level"], ok_origin["level_upper"] = "1e-30", None
    ok_origin["proof"]["inclusion_tree"] = [{"y": [0] * 6}]
    rejects(ok_origin, "inclusion", "below the level")


def test_level_zero_is_rejected_for_direct_certificates() -> None:
    cert = json.loads((ROOT / "proofs" / "quad1d_direct.json").read_text())
    cert["level"], cert["level_upper"] = "0", None
    rejects(cert, "bound", "level must be positive")


# ---------------------------------------------------------------- item 3: fields the claim uses --
@pytest.mark.parametrize(
    "path, value",
    [
        (("system", "dynamics", "f", 1), "Gamma*sin(x3) - 0.31*x2"),
        (("system", "dynamics", "f", 2), "-x3/tau + 0.001*x1"),
        (("system", "dynamics", "g", 2), "1/tau + 0.0001"),
        (("system", "maps", "phi_x", 2), "asin(nu)*1.001"),
        (("system", "maps", "phi_x_inv", 2), "Gamma*sin(x3) - gamma*x2 + 0.001*x1"),
        (("system", "u_e"), "0.001"),
    ],
)
def test_tampered_dynamics_or_maps_fail_the_system_test(paper: dict[str, Any], path: tuple[Any, ...], value: str) -> None:
    bad = copy.deepcopy(paper)
    obj = bad
    for k in path[:-1]:
        obj = obj[k]
    obj[path[-1]] = value
    rejects(bad, "system", "linearise|u_e")


@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda c: c["system"].__setitem__("u_bar", "0.2"), "u_bar"),
        (lambda c: c["system"].__setitem__("u_scale", "2"), "u_scale"),
        (lambda c: c["system"]["workspace"].__setitem__("z2", ["-1.5", "1.6"]), "workspace"),
        (lambda c: c["system"].__setitem__("name", "aircraft"), "name"),
        (lambda c: c["system"].__setitem__("network_inputs", ["z1", "z3", "v"]), "network_inputs"),
        (lambda c: c["A"][0].__setitem__(2, 1), "Brunovsky"),
    ],
)
def test_duplicated_values_must_agree(paper: dict[str, Any], edit: Any, match: str) -> None:
    bad = copy.deepcopy(paper)
    edit(bad)
    with pytest.raises(CheckFailure, match=match):
        check(bad)


@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda c: c.__setitem__("extra", 1), "extra: unknown field"),
        (lambda c: c.__setitem__("gain", {"name": "x"}), "gain: unknown field"),  # format 2 keeps it in summary
        (lambda c: c["system"].__setitem__("description", "x"), "system.description: unknown field"),
        (lambda c: c["network"].__setitem__("input_lower", [0, 0, 0]), "network"),
        (lambda c: c["proof"].__setitem__("notes", []), "proof.notes: unknown field"),
        (lambda c: c["proof"]["inclusion_tree"][0].__setitem__("y", [0]), "inclusion_tree"),
        (lambda c: c.pop("level_upper"), "level_upper: missing"),
        (lambda c: c.__setitem__("format", "flatcert-certificate/9"), "format"),
        (lambda c: c.__setitem__("reason", "why not"), "reason"),
        (lambda c: c.__setitem__("method", "magic"), "method"),
    ],
)
def test_unknown_or_missing_fields_are_structure_errors(paper: dict[str, Any], edit: Any, match: str) -> None:
    bad = copy.deepcopy(paper)
    edit(bad)
    with pytest.raises(CheckFailure, match=match) as exc:
        check(bad)
    assert exc.value.link == "structure"


def test_informational_fields_in_summary_are_not_trusted(paper: dict[str, Any]) -> None:
    ok = copy.deepcopy(paper)
    ok["summary"] = {"gain": {"notes": ["anything"]}, "level_qp": "not even a number"}
    assert check(ok)["status"] == "verified"


def test_format1_certificates_still_check() -> None:
    data = json.loads(FORMAT1.read_text())
    assert data["format"] == "flatcert-certificate/1" and "gain" in data and "tools" in data
    res = check_file(str(FORMAT1))
    assert res["status"] == "verified" and res["format"] == "flatcert-certificate/1"
    data["system"]["dynamics"]["f"][1] = "Gamma*sin(x3)"  # the new links apply to format 1 too
    rejects(data, "system", "linearise")
    data = json.loads(FORMAT1.read_text())
    data["extra"] = 0
    rejects(data, "structure", "unknown field")


def test_shipped_certificates_are_format2_and_report_the_system_test() -> None:
    for name in ("quad1d.json", "quad1d_paper.json", "quad1d_fmpc.json", "quad1d_direct.json"):
        data = json.loads((ROOT / "proofs" / name).read_text())
        assert data["format"] == "flatcert-certificate/2", name
    assert check_file(str(PAPER))["system_test_points"] >= 24


# ---------------------------------------------------------------- item 4: limits -----------------
@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda c: c.__setitem__("level", "1e99999999"), "level: expected an exact number within the limits"),
        (lambda c: c.__setitem__("level", "1" * 401), "level"),
        (lambda c: c.__setitem__("level", [1]), "level: expected an exact number"),
        (lambda c: c.__setitem__("kappa", {"a": 1}), "kappa"),
        (lambda c: c["system"]["maps"].__setitem__("phi_u", "0*nu**10000000 + v"), "integer powers"),
        (lambda c: c["system"]["maps"].__setitem__("phi_u", "-" * 3000 + "v"), "nested"),
        (lambda c: c["system"]["maps"].__setitem__("phi_u", "sin(" * 150 + "v" + ")" * 150), "nested"),
        (lambda c: c["system"]["maps"].__setitem__("phi_u", "v+" * 12000 + "v"), "longer than"),
        (lambda c: c["system"]["definitions"].update({"d0": "z2*z2", **{f"d{i}": f"d{i - 1}*d{i - 1}" for i in range(1, 60)}})
         or c["system"]["maps"].__setitem__("phi_u", "0*d59 + v"), "nodes"),
        (lambda c: c["system"]["definitions"].update({"nu": "nu + 1"}), "refers to itself"),
        (lambda c: c["system"]["maps"].__setitem__("phi_u", "__import__('os')"), "unsupported|unknown"),
        (lambda c: c["proof"].__setitem__("epsilon_tree", [0] * 300 + [-1] * 301), "bisections"),
        (lambda c: c.update(A=[[0] * 30 for _ in range(30)]), "1 <= n <= 24"),
        (lambda c: c["network"]["layers"].insert(0, {"weight": [[0, 0, 0]] * 5000, "bias": [0] * 5000}), "hidden neurons"),
        (lambda c: c["network"].__setitem__("layers", [c["network"]["layers"][0]] * 40), "layers"),
    ],
)
def test_limits_fail_fast_as_structure_errors(paper: dict[str, Any], edit: Any, match: str) -> None:
    bad = copy.deepcopy(paper)
    edit(bad)
    t = time.perf_counter()
    with pytest.raises(CheckFailure, match=match) as exc:
        check(bad)
    assert time.perf_counter() - t < 5.0  # a hang detector, not a timing goal
    assert exc.value.link == "structure", str(exc.value)


@pytest.mark.parametrize(
    "text, match",
    [
        ('{"a": 1, "a": 2}', "key 'a' appears twice"),
        ("[" * 100_000 + "]" * 100_000, "nested deeper"),
        ('{"a": NaN}', "NaN is not a number"),
        ('{"a": 1e401}', "a: number 1e401 exceeds the limits"),
        ('{"a": [1, 2, 3' + "1" * 500 + "]}", r"a\[2\]: number"),
        ("{", "not valid JSON"),
    ],
)
def test_strict_reader(text: str, match: str) -> None:
    with pytest.raises(CheckFailure, match=match) as exc:
        load_exact(text, "x.json")
    assert exc.value.link == "structure" and "x.json" in str(exc.value)


def test_duplicate_key_in_a_certificate_file_exits_2(paper: dict[str, Any], tmp_path: Path, capsys: Any) -> None:
    text = json.dumps(paper)
    bad = tmp_path / "dup.json"
    bad.write_text(text[:-1] + ', "level": "5"}')  # the last one would win in a lax reader
    assert main(["check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "dup.json" in err and "appears twice" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("kind", ["directory", "missing", "binary", "deep", "list"])
def test_check_answers_unreadable_input_with_exit_2(tmp_path: Path, capsys: Any, kind: str) -> None:
    p = tmp_path / "c.json"
    if kind == "directory":
        p.mkdir()
    elif kind == "binary":
        p.write_bytes(b"\xff\xfe\x00")
    elif kind == "deep":
        p.write_text("[" * 100_000 + "]" * 100_000)
    elif kind == "list":
        p.write_text("[1, 2]")
    assert main(["check", str(p)]) == 2
    err = capsys.readouterr().err
    assert str(p) in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


# ---------------------------------------------------------------- the audit's error-bound claim --
def test_check_error_bound(paper: dict[str, Any]) -> None:
    claim = {k: paper[k] for k in ("network", "workspace", "system", "u_bar", "u_scale", "epsilon")}
    claim["epsilon_tree"] = paper["proof"]["epsilon_tree"]
    tree = claim["epsilon_tree"]
    assert check_error_bound(load_exact(json.dumps(claim))) == sum(1 for t in tree if t == -1 or isinstance(t, dict)) > 1
    low = dict(claim, epsilon=str(Fraction(paper["epsilon_lower"]["value"]) * Fraction(99, 100)))
    with pytest.raises(CheckFailure) as exc:
        check_error_bound(load_exact(json.dumps(low)))
    assert exc.value.link == "epsilon"
    with pytest.raises(CheckFailure) as exc:
        check_error_bound(load_exact(json.dumps(dict(claim, extra=1))))
    assert exc.value.link == "structure"


def test_exact_numbers_take_ascii_digits_only() -> None:
    """A decimal or ratio string spelled with other scripts' digits (``"٣.٥"``) is not a number of the
    format: the kernel refuses it instead of reading it as 7/2 (Python's ``\\d`` and ``int`` accept them)."""
    import json as _json
    from pathlib import Path as _Path

    from verify.check import CheckFailure as _Failure, check_certificate as _check, load_exact as _load
    from verify.check.numbers import num as _num

    assert _num("3.5", "level") == _num("7/2", "level")
    for text in ("٣.٥", "١/٢", "1.٥"):
        with pytest.raises(_Failure):
            _num(text, "level")
    data = _json.loads((_Path(__file__).parents[2] / "proofs" / "quad1d.json").read_text())
    data["level"] = "١.٦"
    with pytest.raises(_Failure):
        _check(_load(_json.dumps(data)))
