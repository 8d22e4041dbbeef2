"""``verify simulate`` (through :func:`verify.control.cli.main`, the parser the lead wires into verify.cli)."""

from __future__ import annotations

import json
from contextlib import nullcontext

import pytest

from verify.control.cli import main

from .conftest import PROOFS

KEYS = {"dt", "t", "x", "u", "compute_ms", "constraint_ok", "converged", "applicable", "settings"}


def run_json(capsys, *argv):
    code = main(["quad1d", *argv, "--json"])
    out = capsys.readouterr().out
    return code, json.loads(out)


def test_erg_case_1_json(capsys):
    code, d = run_json(capsys, "--controller", "erg", "--case", "1")
    assert code == 0 and KEYS <= d.keys()
    assert d["applicable"] is True and d["dt"] == 0.02
    assert len(d["x"]) == len(d["u"]) + 1 == len(d["t"]) and d["x"][0] == [-2.0, -0.5, 0.085]
    assert {"max", "mean"} <= d["compute_ms"].keys()
    assert d["constraint_ok"] is True and d["converged"] is True
    assert d["settings"]["t_final"] == 20.0 and "trace" not in d


def test_options_and_trace(capsys):
    code, d = run_json(capsys, "--controller", "erg", "--case", "2", "--dt", "0.05", "--t-final", "1", "--trace")
    assert code == 0 and d["dt"] == 0.05 and len(d["u"]) == 20 and len(d["trace"]["r_f"]) == 20


def test_clf_case_2_not_applicable(capsys):
    code, d = run_json(capsys, "--controller", "clf", "--case", "2")
    assert code == 3 and d["applicable"] is False and "above the certified level" in d["reason"]


def test_fmpc_with_an_unverified_certificate(capsys, tmp_path):
    cert = json.loads((PROOFS / "quad1d_fmpc.json").read_text())
    cert["status"] = "inconclusive"
    p = tmp_path / "c.json"
    p.write_text(json.dumps(cert))
    code, d = run_json(capsys, "--controller", "fmpc", "--case", "1", "--certificate", str(p))
    assert code == 3 and d["applicable"] is False and "status 'inconclusive'" in d["reason"]


def test_fmpc_short_run_with_a_given_horizon(capsys):
    pytest.importorskip("casadi")
    code, d = run_json(capsys, "--controller", "fmpc", "--case", "1", "--horizon", "23", "--t-final", "0.5")
    assert code == 0 and d["settings"]["horizon_steps"] == 23 and len(d["u"]) == 25
    assert "horizon_search" not in d["settings"] and d["constraint_ok"] is True


def test_text_output(capsys):
    assert main(["quad1d", "--controller", "clf", "--case", "1", "--t-final", "1"]) == 0
    out = capsys.readouterr().out
    assert "compute time per step" in out and "constraint |u| <= 0.1745: ok" in out


@pytest.mark.parametrize(
    "argv, code, message",
    [
        (["aircraft", "--controller", "erg", "--case", "1"], 2, "no such scenario for model 'aircraft'"),
        (["quad1d", "--controller", "erg", "--x0", "1", "2"], 2, "--x0: expected 3 finite numbers"),
        (["quad1d", "--controller", "erg"], 2, "give --case"),
        (["nosuchmodel", "--controller", "erg", "--case", "1"], 2, "nosuchmodel"),
        (["quad1d", "--controller", "erg", "--case", "1", "--certificate", "/nonexistent.json"], 2, "cannot read"),
        (["quad1d", "--controller", "erg", "--case", "1", "--dt", "-1"], 2, "positive number"),
    ],
)
def test_bad_input(capsys, argv, code, message):
    with pytest.raises(SystemExit) if "--dt" in argv else nullcontext():  # argparse exits with 2
        assert main(argv) == code
    assert message in capsys.readouterr().err


def test_missing_default_certificate_is_not_applicable(capsys):
    code = main(["aircraft", "--controller", "fmpc", "--x0", "0.1", "0", "--json"])
    d = json.loads(capsys.readouterr().out)
    assert code == 3 and "no certificate" in d["reason"] and "--gain fmpc" in d["reason"]


@pytest.mark.slow
@pytest.mark.parametrize("controller, case", [("erg", 1), ("erg", 2), ("clf", 1), ("fmpc", 1), ("fmpc", 2), ("qmpc", 1), ("qmpc", 2)])
def test_every_default_run(capsys, controller, case):
    if controller in ("fmpc", "qmpc"):
        pytest.importorskip("casadi")
    code, d = run_json(capsys, "--controller", controller, "--case", str(case))
    assert code == 0 and KEYS <= d.keys() and d["constraint_ok"] and d["converged"]
