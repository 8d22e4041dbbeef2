"""The README's walk-through on a user's own model folder (examples/pendulum): the model loads
(phi_u proven defined, maps tested), `verify train DIR` writes a network, `verify certify DIR`
verifies with the shipped one and the kernel accepts the certificate."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from verify.check import check_file
from verify.cli import main
from verify.model import load_model

DIR = Path(__file__).resolve().parents[2] / "examples" / "pendulum"


def test_model_folder_loads() -> None:
    m = load_model(str(DIR))
    assert m.name == "pendulum" and list(m.network_inputs) == ["z1", "v"]


def test_certify_the_example(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "pendulum.json"
    assert main(["certify", str(DIR), "--out", str(out), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["status"] == "verified"
    assert check_file(str(out))["status"] == "verified"
    assert float(res["level"]) > 0.1  # 0.972 of the direct route's 0.1081 (README)


def test_train_the_example(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "net.json"
    assert main(["train", str(DIR), "--hidden", "3", "--mse-steps", "40", "--minimax-steps", "40", "--restarts", "1",
                 "--out", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["hidden"] == [3] and out.is_file()
