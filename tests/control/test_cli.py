"""``verify simulate`` (through :func:`verify.cli.simulate.main`, the parser the lead wires into verify.cli.app)."""

from __future__ import annotations

import json
from contextlib import nullcontext

import pytest

from verify.cli.simulate import main

from .conftest import PROOFS

KEYS = {"dt", "compute_ms", "constraint_ok", "converged", "applicable", "settings"}
#: The per-step data, printed only with --trajectories (after the summary).
TRAJECTORIES = {"t", "x", "u"}


def run_json(capsys, *argv):
    code = main(["quad1d", *argv, "--json"])
    out = capsys.readouterr().out
    return code, json.loads(out)


def test_erg_case_1_json(capsys):
    code, d = run_json(capsys, "--controller", "erg", "--case", "1", "--trajectories")
    assert code == 0 and KEYS | TRAJECTORIES <= d.keys()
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
    assert code == 3 and d["applicable"] is False and "the kernel finds" in d["reason"] and "'inconclusive'" in d["reason"]


def test_fmpc_short_run_with_a_given_horizon(capsys):
    pytest.importorskip("casadi")
    code, d = run_json(capsys, "--controller", "fmpc", "--case", "1", "--horizon", "23", "--t-final", "0.5",
                       "--trajectories")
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
    assert code == 0 and KEYS <= d.keys() and d["constraint_ok"] and d["converged"] and not TRAJECTORIES & d.keys()


# ------------------------------------------------------------------------------------------------
# the trust boundary: the kernel decides, never the certificate's status string (issue 9, item 2)
# ------------------------------------------------------------------------------------------------
PAPER = PROOFS / "quad1d_paper.json"  # a quad1d certificate the kernel checks in a fraction of a second


def _tampered(tmp_path, source, name="tampered.json", **over):
    d = json.loads(source.read_text())
    d.update(over)
    p = tmp_path / name
    p.write_text(json.dumps(d))
    return p


def _refused(capsys, argv, path, link):
    """Exit 1, nothing on stdout, one line on stderr naming the file and the failed link."""
    code = main(argv)
    cap = capsys.readouterr()
    assert code == 1, cap
    assert cap.out == ""
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and f"rejected by the kernel: {link}" in lines[0], cap.err


@pytest.mark.parametrize("controller", ["clf", "erg"])
@pytest.mark.parametrize("json_flag", [[], ["--json"]])
def test_a_certificate_the_kernel_rejects_is_refused(capsys, tmp_path, controller, json_flag):
    p = _tampered(tmp_path, PAPER, level="5")  # status still "verified"
    _refused(capsys, ["quad1d", "--controller", controller, "--x0", "-1", "-0.3", "0.05", "--t-final", "1",
                      "--certificate", str(p), *json_flag], p, "faces")


def test_a_broken_proof_under_a_verified_status_is_refused(capsys, tmp_path):
    d = json.loads(PAPER.read_text())
    d["proof"]["inclusion_tree"][3]["y"][2] = 1.0  # one multiplier of one leaf
    assert d["status"] == "verified"
    p = tmp_path / "broken.json"
    p.write_text(json.dumps(d))
    _refused(capsys, ["quad1d", "--controller", "clf", "--x0", "-1", "-0.3", "0.05", "--certificate", str(p)],
             p, "inclusion")


def test_a_tampered_fmpc_terminal_set_is_refused(capsys, tmp_path):
    p = _tampered(tmp_path, PROOFS / "quad1d_fmpc.json", level="50")
    _refused(capsys, ["quad1d", "--controller", "fmpc", "--case", "1", "--horizon", "23", "--t-final", "0.1",
                      "--certificate", str(p), "--json"], p, "faces")


@pytest.mark.parametrize("controller", ["clf", "erg"])
def test_an_inconclusive_certificate_is_not_applicable(capsys, tmp_path, controller):
    p = _tampered(tmp_path, PAPER, status="inconclusive")
    code, d = run_json(capsys, "--controller", controller, "--x0", "-1", "-0.3", "0.05", "--certificate", str(p))
    assert code == 3 and d["applicable"] is False and "the kernel finds" in d["reason"]


def test_the_checked_certificate_is_recorded(capsys):
    code, d = run_json(capsys, "--controller", "clf", "--x0", "-1", "-0.3", "0.05", "--t-final", "0.1",
                       "--certificate", str(PAPER))
    assert code == 0
    rec = d["settings"]["certificate"]
    assert rec["status"] == "verified" and rec["kernel"]["checked"] is True and rec["gain"] == "paper_clf"


def test_a_certificate_is_used_only_for_the_system_it_was_checked_for(capsys, tmp_path):
    import shutil

    folder = tmp_path / "quad1d"  # the same name, another plant (tau = 0.25)
    shutil.copytree(PROOFS.parent / "models" / "quad1d", folder)
    toml = folder / "model.toml"
    text = toml.read_text()
    assert 'tau = "0.2"' in text
    toml.write_text(text.replace('tau = "0.2"', 'tau = "0.25"'))
    code = main([str(folder), "--controller", "erg", "--x0", "-1", "-0.3", "0.05", "--certificate", str(PAPER)])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert str(PAPER) in err and "system.parameters: the certificate was checked for another system" in err


def test_a_simulation_violating_the_input_bound_does_not_exit_0(capsys):
    # the ERG sampled every 0.5 s from case 2 overshoots |u| <= u_bar (a sampling effect)
    code, d = run_json(capsys, "--controller", "erg", "--case", "2", "--dt", "0.5", "--t-final", "10")
    assert code == 1 and d["constraint_ok"] is False and d["violations"] > 0 and d["max_abs_u"] > d["u_bar"]
    code = main(["quad1d", "--controller", "erg", "--case", "2", "--dt", "0.5", "--t-final", "10"])
    cap = capsys.readouterr()
    assert code == 1 and "VIOLATED" in cap.out and "input bound violated" in cap.err


def test_qmpc_takes_no_certificate(capsys):
    code = main(["quad1d", "--controller", "qmpc", "--case", "1", "--certificate", str(PAPER)])
    assert code == 2 and "qmpc controller uses no certificate" in capsys.readouterr().err
