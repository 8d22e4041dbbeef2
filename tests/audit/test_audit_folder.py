"""``verify audit FOLDER``: every network file of a folder, one row each, the same as each file alone;
rows in name order; the batch's exit-code rule (1, then 2, then 3, then 0); the JSON shape; the same
rows on a two-worker cluster."""

from __future__ import annotations

import json
import re
import shutil
from fractions import Fraction
from pathlib import Path
from typing import Any

import pytest

from verify.audit import BatchRow, audit_folder, batch_exit_code, network_files
from verify.cli.app import main
from verify.errors import InputError

ROOT = Path(__file__).resolve().parents[2]
NET = ROOT / "models" / "quad1d" / "network.json"
#: Between the shipped network's certified epsilon (0.00230152) and the scaled copy's witness (0.00701).
CLAIM = "0.0025"
#: Between the shipped network's witness (0.0022807) and its certified epsilon: undecided in 1 ms.
UNDECIDED = ["--claimed-epsilon", "0.00229", "--time-limit", "0.001"]
#: Fields that are timings (they differ from run to run, nothing else may).
TIMINGS = {"timings", "seconds", "kernel_seconds"}


def strip(d: Any) -> Any:
    if isinstance(d, dict):
        return {k: strip(v) for k, v in d.items() if k not in TIMINGS}
    if isinstance(d, list):
        return [strip(v) for v in d]
    return d


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, dict[str, Any] | None, str, str]:
    rc = main(list(argv))
    cap = capsys.readouterr()
    out = json.loads(cap.out) if cap.out.startswith("{") else None
    return rc, out, cap.out, cap.err


def scaled_copy(path: Path, factor: float = 1.02) -> None:
    """The shipped network with its output layer scaled: a larger error (epsilon 0.00708)."""
    d = json.loads(NET.read_text())
    last = d["layers"][-1]
    last["weight"] = [[w * factor for w in row] for row in last["weight"]]
    last["bias"] = [b * factor for b in last["bias"]]
    path.write_text(json.dumps(d))


def folder(tmp_path: Path, *names: str) -> Path:
    """A folder with the named files: ``net`` the shipped network, ``scaled`` its scaled copy,
    ``bad`` an unreadable file, ``copy`` a second copy of the shipped one."""
    f = tmp_path / "nets"
    f.mkdir()
    for name in names:
        kind = name.split("_", 1)[1].split(".")[0]
        if kind in ("net", "copy"):
            shutil.copy(NET, f / name)
        elif kind == "scaled":
            scaled_copy(f / name)
        elif kind == "bad":
            (f / name).write_text('{"inputs": [\n')
        else:  # pragma: no cover - a typo in a test
            raise AssertionError(name)
    return f


# ------------------------------------------------------------------------------------------------
def test_folder_rows_are_the_single_file_audits_in_name_order(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # written out of name order, beside files that are not audited
    f = folder(tmp_path, "c_bad.json", "a_scaled.json", "b_net.json")
    (f / "notes.txt").write_text("not a network\n")
    shutil.copy(NET, f / ".hidden.json")  # a dot file: skipped
    (f / "sub").mkdir()
    shutil.copy(NET, f / "sub" / "deeper.json")  # not recursive
    assert [p.name for p in network_files(f)] == ["a_scaled.json", "b_net.json", "c_bad.json"]
    rc, out, _, err = run(capsys, "audit", str(f), "--model", "quad1d", "--claimed-epsilon", CLAIM, "--json")
    assert out is not None, err
    assert rc == 1  # a false claim (a_scaled), whatever the other rows say
    rows = out["networks"]
    assert [r["file"] for r in rows] == ["a_scaled.json", "b_net.json", "c_bad.json"]
    assert [r.get("claim") for r in rows] == ["false", "holds", None]
    for row in rows:
        single_rc, single, _, single_err = run(capsys, "audit", str(f / row["file"]), "--model", "quad1d",
                                               "--claimed-epsilon", CLAIM, "--json")
        assert row["exit_code"] == single_rc
        assert row["network"] == str(f / row["file"])
        if single is None:  # the unreadable file: the row carries the one line the file alone prints
            assert single_rc == 2 and set(row) == {"file", "network", "error", "exit_code"}
            assert single_err == f"verify audit: error: {row['error']}\n"
            assert "not valid JSON" in row["error"]
        else:
            assert strip({k: v for k, v in row.items() if k not in ("file", "exit_code")}) == strip(single)
    assert rows[0]["counterexample"]["error"] > float(CLAIM)
    assert out["summary"] == {"networks": 3, "no_claim": 0, "holds": 1, "false": 1, "undecided": 0, "error": 1,
                              "exit_code": 1}


def test_json_shape_follows_the_json_rule(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = folder(tmp_path, "a_net.json", "b_bad.json")
    rc, out, raw, _ = run(capsys, "audit", str(f), "--model", "quad1d", "--claimed-epsilon", "1/400", "--json")
    assert rc == 2 and out is not None  # the claim holds for a_net; b_bad was not audited
    assert raw.startswith('{\n "folder": ') and raw.endswith("}\n")  # one object, indented by one space
    assert list(out) == ["folder", "model", "config", "claimed_epsilon", "claimed_epsilon_exact", "networks",
                         "summary", "seconds"]
    assert out["model"] == "quad1d" and out["config"] is None and out["folder"] == str(f)
    assert out["claimed_epsilon"] == 0.0025 and out["claimed_epsilon_exact"] == "0.0025"
    row = out["networks"][0]
    assert list(row)[0] == "file" and list(row)[-1] == "exit_code" and row["claim"] == "holds"
    assert Fraction(row["epsilon_exact"]) <= Fraction(1, 400) and row["claimed_epsilon_exact"] == "0.0025"
    s = out["summary"]
    assert sum(s[k] for k in ("no_claim", "holds", "false", "undecided", "error")) == s["networks"] == 2
    assert s == {"networks": 2, "no_claim": 0, "holds": 1, "false": 0, "undecided": 0, "error": 1, "exit_code": 2}
    # without a claim: no claim fields at the top, every audited row is "no_claim"
    rc, out, _, _ = run(capsys, "audit", str(f), "--model", "quad1d", "--json")
    assert rc == 2 and out is not None and "claimed_epsilon" not in out and "gain" not in out
    assert out["summary"]["no_claim"] == 1 and out["networks"][0]["verdict"] is None


@pytest.mark.parametrize(("codes", "expected"), [
    ([], 0), ([0, 0], 0), ([0, 3], 3), ([3, 2], 2), ([2, 0], 2), ([3, 1], 1), ([2, 1, 3], 1), ([0, 1], 1), ([3, 3], 3),
])
def test_the_exit_code_rule(codes: list[int], expected: int) -> None:
    assert batch_exit_code(codes) == expected


def test_the_exit_code_rule_refuses_other_codes() -> None:
    with pytest.raises(ValueError, match=r"exit codes: expected 0, 1, 2 or 3, found \[5\]"):
        batch_exit_code([0, 5])


@pytest.mark.parametrize(("names", "extra", "expected", "summary"), [
    (("a_net.json", "b_copy.json"), ["--claimed-epsilon", CLAIM], 0, {"holds": 2}),
    (("a_net.json", "b_copy.json"), [], 0, {"no_claim": 2}),
    (("a_net.json", "b_copy.json"), UNDECIDED, 3, {"undecided": 2}),
    (("a_net.json", "b_bad.json"), UNDECIDED, 2, {"undecided": 1, "error": 1}),  # not audited ranks above undecided
    (("a_net.json", "b_scaled.json"), UNDECIDED, 1, {"undecided": 1, "false": 1}),  # a false claim is never hidden
    (("a_bad.json", "b_scaled.json"), ["--claimed-epsilon", CLAIM], 1, {"error": 1, "false": 1}),
    (("a_net.json", "b_bad.json"), [], 2, {"no_claim": 1, "error": 1}),
])
def test_exit_codes_of_a_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str], names: tuple[str, ...],
                                extra: list[str], expected: int, summary: dict[str, int]) -> None:
    f = folder(tmp_path, *names)
    rc, out, _, err = run(capsys, "audit", str(f), "--model", "quad1d", *extra, "--json")
    assert out is not None, err
    assert rc == expected == out["summary"]["exit_code"]
    assert {k: v for k, v in out["summary"].items() if k not in ("networks", "exit_code") and v} == summary
    assert batch_exit_code(r["exit_code"] for r in out["networks"]) == rc


def test_text_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = folder(tmp_path, "b_scaled.json", "a_net.json", "c_bad.json")
    rc, out, raw, _ = run(capsys, "audit", str(f), "--model", "quad1d", "--claimed-epsilon", CLAIM)
    assert rc == 1 and out is None
    lines = raw.splitlines()
    assert lines[0] == f"model quad1d; 3 network files in {f}; claimed epsilon {CLAIM}"
    assert lines[1].split() == ["file", "layers", "regions", "epsilon", "claim", "seconds"]
    a, b, c = lines[3:6]
    assert a.split()[:5] == ["a_net.json", "3-5-1", "4", "0.00230152", "HOLDS"]
    assert b.split()[:5] == ["b_scaled.json", "3-5-1", "4", "0.00708041", "FALSE"]
    assert c.startswith("c_bad.json") and "error (exit 2)" in c and "not valid JSON" in c
    assert any(line.startswith("b_scaled.json: counterexample z2 = ") for line in lines)
    assert lines[-1] == "summary: 3 networks (1 holds, 1 false, 1 error); exit 1"


def test_a_folder_of_one_network_is_that_network(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = folder(tmp_path, "a_net.json")
    rc, out, _, _ = run(capsys, "audit", str(f), "--model", "quad1d", "--json")
    assert rc == 0 and out is not None
    _, single, _, _ = run(capsys, "audit", str(f / "a_net.json"), "--model", "quad1d", "--json")
    assert strip(out["networks"][0]) == {"file": "a_net.json", **strip(single), "exit_code": 0}


@pytest.mark.parametrize(("setup", "argv", "message"), [
    ("empty", [], r"no network file \(\*\.json, \*\.onnx, \*\.pt, \*\.pth\) in the folder"),
    ("nets", ["--claimed-epsilon", "-1"], "--claimed-epsilon: expected a finite number >= 0"),
    ("nets", ["--gain", "no_such_gain"], "unknown gain"),
    ("nets", ["--report", "SELF"], "is the audited folder"),
    ("nets", ["--report", "FILE"], "exists and is not a directory"),
])
def test_bad_input_is_one_line_before_any_work(tmp_path: Path, capsys: pytest.CaptureFixture[str], setup: str,
                                               argv: list[str], message: str) -> None:
    if setup == "empty":
        f = tmp_path / "nets"
        f.mkdir()
        (f / "notes.txt").write_text("no network here\n")
    else:
        f = folder(tmp_path, "a_net.json", "b_bad.json")
    (tmp_path / "file").write_text("")
    argv = [str(f) if a == "SELF" else str(tmp_path / "file") if a == "FILE" else a for a in argv]
    before = sorted(p.name for p in tmp_path.rglob("*"))
    rc, out, raw, err = run(capsys, "audit", str(f), "--model", "quad1d", *argv)
    assert rc == 2 and raw == "" and out is None
    assert err.count("\n") == 1 and err.startswith("verify audit: error: "), err
    assert re.search(message, err), err
    assert sorted(p.name for p in tmp_path.rglob("*")) == before  # nothing written


def test_library_errors_name_the_field(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not a folder"):
        network_files(tmp_path / "missing")
    with pytest.raises(InputError, match="--time-limit: expected a positive number"):
        audit_folder(tmp_path, "quad1d", time_limit=0)
    with pytest.raises(ValueError, match="exactly one of result and error"):
        BatchRow("a.json", "a.json", None)
    with pytest.raises(ValueError, match="error_exit: expected 1, 2 or 3"):
        BatchRow("a.json", "a.json", None, "bad", 0)


def test_report_of_a_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("matplotlib", reason="reports need matplotlib (extra 'report')")
    f = folder(tmp_path, "a_net.json", "b_bad.json")
    rep = tmp_path / "rep"
    rc, out, _, _ = run(capsys, "audit", str(f), "--model", "quad1d", "--report", str(rep), "--json")
    assert rc == 2 and out is not None
    assert sorted(p.name for p in rep.iterdir()) == ["a_net_json", "audit.json"]  # no report for the unread file
    assert json.loads((rep / "audit.json").read_text()) == out and out["report"] == str(rep / "audit.json")
    row = out["networks"][0]
    assert row["report"] == str(rep / "a_net_json" / "index.html")
    alone = json.loads((rep / "a_net_json" / "audit.json").read_text())
    assert strip(alone) == strip({k: v for k, v in row.items() if k not in ("file", "exit_code", "report")})
    page = (rep / "a_net_json" / "index.html").read_text(encoding="utf-8")
    assert 'id="audit"' in page and f"verify audit {f / 'a_net.json'} --model quad1d --report {rep / 'a_net_json'}" in page


def test_two_workers_give_the_same_rows(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("distributed")
    f = folder(tmp_path, "b_scaled.json", "a_net.json", "c_bad.json")
    rc, here, _, _ = run(capsys, "audit", str(f), "--model", "quad1d", "--claimed-epsilon", CLAIM, "--json")
    rc2, there, _, err = run(capsys, "audit", str(f), "--model", "quad1d", "--claimed-epsilon", CLAIM, "--json",
                             "--workers", "2")
    assert rc == rc2 == 1 and there is not None, err
    assert strip(there) == strip(here)


def test_an_error_row_has_the_exit_code_and_line_of_the_single_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                                     capsys: pytest.CaptureFixture[str]) -> None:
    """A solver in doubt is an undecided row (exit 3, inconclusive), a kernel rejection exit 1, as ``verify audit
    FILE`` reports them (one mapping, :func:`verify.errors.exit_code`, serves both)."""
    import verify.audit.run as run_mod
    from verify.errors import CertificateRejected, SolverError

    f = folder(tmp_path, "a_net.json", "b_net.json")
    errors = {"a_net.json": SolverError("HiGHS: time limit reached\nsecond line"),
              "b_net.json": CertificateRejected("x.json: rejected by the kernel: epsilon: leaf 3", link="epsilon")}

    def fake(path: Any, *args: Any, **kwargs: Any) -> Any:
        raise errors[Path(path).name]

    import verify.audit as audit_pkg

    monkeypatch.setattr(run_mod, "audit_network", fake)  # the folder's rows
    monkeypatch.setattr(audit_pkg, "audit_network", fake)  # verify audit FILE
    rc, out, _, _ = run(capsys, "audit", str(f), "--model", "quad1d", "--json")
    assert out is not None
    assert [(r["file"], r["exit_code"], r["error"]) for r in out["networks"]] == [
        ("a_net.json", 3, "HiGHS: time limit reached"), ("b_net.json", 1, "x.json: rejected by the kernel: epsilon: leaf 3")]
    assert rc == 1  # the rejection outranks the undecided row
    for name, code, kind in (("a_net.json", 3, "inconclusive"), ("b_net.json", 1, "error")):
        single_rc, _, _, err = run(capsys, "audit", str(f / name), "--model", "quad1d", "--json")
        assert single_rc == code and err.strip().startswith(f"verify audit: {kind}: ")
