"""verify sweep on a small sweep (aircraft, widths 3 and 5, few training steps): one row per
network, every certificate accepted by the kernel, the level ratio against the direct route, the
files, JSON and the figure."""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import pytest

from verify.check import check_file
from verify.cli import main


def test_small_sweep(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # on a two-worker local cluster (one task per network): the networks and certificates are
    # those of an in-process run (checked below for the first network)
    pytest.importorskip("distributed")
    out = tmp_path / "sweep"
    args = ["sweep", "aircraft", "--widths", "3", "5", "--mse-steps", "80", "--minimax-steps", "80",
            "--restarts", "1", "--gain", "lmi_k0.1", "--out", str(out), "--json", "--workers", "2"]
    assert main(args) == 0
    res = json.loads(capsys.readouterr().out)
    rows = res["rows"]
    assert [r["hidden"] for r in rows] == [[3], [5]]
    ref = Fraction(res["reference_level"])
    for r in rows:
        assert r["status"] == "verified"
        assert check_file(r["certificate_file"])["status"] == "verified"
        assert r["level_ratio"] == pytest.approx(float(Fraction(r["level"]) / ref))
        assert 0 < r["level_ratio"] < 1.01 and r["leaves"] >= 1 and r["regions"] >= 1
        assert Path(r["network_file"]).is_file()
    assert (out / "sweep.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads((out / "sweep.json").read_text())["rows"] == rows
    # the same network and certificate in process
    from verify.certify.pipeline import certify_model
    from verify.model import load_model
    from verify.network import load_network
    from verify.training import train_for_sup

    tn = train_for_sup(load_model("aircraft"), (3,), seed=0, mse_steps=80, minimax_steps=80, restarts=1)
    net = load_network(rows[0]["network_file"])
    assert all((a == b).all() for a, b in zip(net.weights, tn.network.weights))
    assert all((a == b).all() for a, b in zip(net.biases, tn.network.biases))
    again = certify_model("aircraft", gain_name="lmi_k0.1", network_path=rows[0]["network_file"])
    assert json.dumps(again.certificate, indent=1, sort_keys=True) + "\n" == Path(rows[0]["certificate_file"]).read_text()
    # the report gains the sweep's figure and table
    rep = tmp_path / "report"
    cert = Path(__file__).resolve().parents[2] / "proofs" / "aircraft_tight.json"
    assert main(["report", str(cert), "--out", str(rep), "--sweep", str(out)]) == 0
    page = (rep / "index.html").read_text()
    assert "fig_sweep.png" in page and 'id="sweep"' in page and (rep / "fig_sweep.png").is_file()
    assert main(["report", str(cert), "--out", str(tmp_path / "r2"), "--sweep", str(tmp_path / "nothing")]) == 2


def test_sweep_needs_widths(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["sweep", "aircraft"])
    assert exc.value.code == 2


def test_sweep_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Unknown model, an --out that is a file, a malformed sweep file for the report: one line on
    stderr, exit 2, nothing written."""
    assert main(["sweep", "nosuchmodel", "--widths", "3"]) == 2
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["sweep", "aircraft", "--widths", "3", "--out", str(f)]) == 2
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "sweep.json").write_text('{"rows": 5}')
    cert = Path(__file__).resolve().parents[2] / "proofs" / "aircraft_tight.json"
    assert main(["report", str(cert), "--out", str(tmp_path / "rep"), "--sweep", str(bad)]) == 2
    assert not (tmp_path / "rep").exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all("Traceback" not in e for e in err) and "sweep.json" in err[2]
