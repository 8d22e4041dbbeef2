"""The command line: subcommands, JSON output, exit codes, one-line errors, no partial files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from verify.cli.app import main
from verify.network import ReluNetwork, load_network, save_network
from verify.regions import enumerate_regions

ROOT = Path(__file__).resolve().parents[2]


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.mark.parametrize("sub", ["regions", "train", "level", "certify", "check"])
def test_help(sub: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main([sub, "--help"])
    assert exc.value.code == 0
    assert sub in capsys.readouterr().out


def test_regions_json_matches_library(capsys: pytest.CaptureFixture[str]) -> None:
    path = ROOT / "models" / "quad1d" / "network.json"
    net = load_network(path)
    rc, out, _ = run(capsys, "regions", str(path), "--lower", "-3.2", "-2.3", "-1.6", "--upper", "3.2", "2.3", "1.6", "--json")
    assert rc == 0
    data = json.loads(out)
    expected = enumerate_regions(net, np.array([-3.2, -2.3, -1.6]), np.array([3.2, 2.3, 1.6]))
    assert data["regions"] == len(expected)
    # default box: the network's own input_lower / input_upper
    rc, out, _ = run(capsys, "regions", str(path), "--json", "--list")
    assert rc == 0 and json.loads(out)["regions"] == len(expected)
    assert len(json.loads(out)["list"]) == len(expected)


def test_regions_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = ROOT / "models" / "quad1d" / "network.json"
    rc, _, err = run(capsys, "regions", str(path), "--lower", "-1", "-1", "--upper", "1", "1")
    assert rc == 2 and "--lower: expected 3 numbers" in err and len(err.strip().splitlines()) == 1
    rc, _, err = run(capsys, "regions", str(path), "--lower", "1", "1", "1", "--upper", "-1", "1", "1")
    assert rc == 2 and "below its upper bound" in err
    bad = tmp_path / "nan.json"
    bad.write_text(json.dumps({"inputs": ["v"], "layers": [{"weight": [[1.0]], "bias": [0.0]}, {"weight": [[float("nan")]], "bias": [0.0]}]}).replace("NaN", "NaN"))
    rc, _, err = run(capsys, "regions", str(bad), "--lower", "-1", "--upper", "1")
    assert rc == 2 and "non-finite" in err and "Traceback" not in err


def test_train_is_deterministic(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    outs = []
    for k in range(2):
        out = tmp_path / f"net{k}.json"
        rc, text, _ = run(capsys, "train", "quad1d", "--hidden", "5", "--mse-steps", "60", "--minimax-steps", "60", "--restarts", "1",
                          "--seed", "3", "--out", str(out), "--json")
        assert rc == 0
        summary = json.loads(text)
        assert summary["sampled_max_error"] > 0
        outs.append(out.read_text())
    assert outs[0] == outs[1]
    net = load_network(tmp_path / "net0.json")
    assert net.inputs == ("z2", "z3", "v") and net.hidden_sizes == (5,)
    assert net.metadata["training"]["settings"]["seed"] == 3


def test_train_selects_the_width(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Without --hidden the width grows until the sampled max error meets the target; an
    unreachable target keeps the best width tried and says so."""
    base = ["train", "quad1d", "--mse-steps", "40", "--minimax-steps", "40", "--restarts", "1", "--max-width", "8"]
    rc, text, _ = run(capsys, *base, "--target-epsilon", "1e-12", "--out", str(tmp_path / "a.json"), "--json")
    s = json.loads(text)
    assert rc == 0 and s["target_met"] is False and [t["hidden"] for t in s["widths_tried"]] == [[5], [8]]
    assert s["sampled_max_error"] == min(t["sampled_max_error"] for t in s["widths_tried"])
    rc, text, _ = run(capsys, *base, "--target-epsilon", "10", "--out", str(tmp_path / "b.json"), "--json")
    s = json.loads(text)
    assert rc == 0 and s["target_met"] is True and s["hidden"] == [5] and len(s["widths_tried"]) == 1
    rc, _, err = run(capsys, *base, "--hidden", "5", "--target-epsilon", "1", "--out", str(tmp_path / "c.json"))
    assert rc == 2 and "--target-epsilon" in err
    with pytest.raises(SystemExit) as exc:  # a usage error from argparse
        run(capsys, *base, "--target-epsilon", "-1", "--out", str(tmp_path / "c.json"))
    assert exc.value.code == 2 and not (tmp_path / "c.json").exists()


def test_certify_bad_input_writes_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cert.json"
    rc, _, err = run(capsys, "certify", "nosuchmodel", "--out", str(out))
    assert rc == 2 and len(err.strip().splitlines()) == 1 and not out.exists()
    rc, _, err = run(capsys, "certify", "quad1d", "--gain", "nosuchgain", "--out", str(out))
    assert rc == 2 and "nosuchgain" in err and not out.exists()
    wrong = ReluNetwork(("z1", "z2", "v"), (np.ones((2, 3)), np.ones((1, 2))), (np.zeros(2), np.zeros(1)))
    save_network(wrong, tmp_path / "wrong.json")
    rc, _, err = run(capsys, "certify", "quad1d", "--network", str(tmp_path / "wrong.json"), "--out", str(out))
    assert rc == 2 and "inputs" in err and not out.exists()


def test_no_subcommand_is_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([]) == 2
    with pytest.raises(SystemExit) as exc:
        main(["nosuch"])
    assert exc.value.code == 2
