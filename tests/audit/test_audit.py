"""``verify audit``: network facts, claims decided with re-evaluated counterexamples, formats agree."""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from verify.audit import audit_network, network_facts
from verify.errors import InputError
from verify.model import load_model
from verify.network import ReluNetwork, load_network, save_network
from verify.cli.app import main

from tests.strategies import boxes, networks

ROOT = Path(__file__).resolve().parents[2]
PAPER_NET = ROOT / "models" / "quad1d" / "network_paper.json"
PAPER = ["--model", "quad1d", "--config", "paper"]
#: Keys that differ between formats of the same network by construction (file, timings).
VOLATILE = {"network", "format", "input_names_from", "timings", "seconds", "kernel_seconds"}


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, dict[str, Any] | None, str]:
    rc = main(list(argv))
    cap = capsys.readouterr()
    out = json.loads(cap.out) if cap.out.strip().startswith("{") else None
    return rc, out, cap.err


def strip(d: Any) -> Any:
    if isinstance(d, dict):
        return {k: strip(v) for k, v in d.items() if k not in VOLATILE}
    if isinstance(d, list):
        return [strip(v) for v in d]
    return d


@pytest.fixture(scope="module")
def paper_model():  # type: ignore[no-untyped-def]
    return load_model("quad1d", config="paper")


@pytest.fixture(scope="module")
def paper_net() -> ReluNetwork:
    return load_network(PAPER_NET)


# ------------------------------------------------------------------------------------------------
def test_no_claim_reports_the_facts(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = run(capsys, "audit", str(PAPER_NET), *PAPER, "--json")
    assert rc == 0 and out is not None
    for key in ("output_range", "regions", "lipschitz", "stable_neurons", "epsilon", "epsilon_lower"):
        assert key in out, key
    assert out["verdict"] is None and "counterexample" not in out
    assert out["inputs"] == ["z2", "z3", "v"] and out["layers"] == [3, 5, 1]
    assert out["regions"] == 2 and out["stable_neurons"] == 4 and out["dead_neurons"] == 1
    lo, hi = out["output_range"]
    assert lo < 0 < hi
    # the MILP optimum and the solver-free vertex maximum agree
    np.testing.assert_allclose(out["output_range"], out["output_range_detail"]["vertex_check"], rtol=1e-9, atol=1e-12)
    assert Fraction(out["epsilon_exact"]) >= Fraction(repr(out["epsilon_lower"]["value"]))
    assert out["warnings"] == []


def test_wrong_claim_gives_a_real_counterexample(capsys: pytest.CaptureFixture[str], paper_model, paper_net) -> None:  # type: ignore[no-untyped-def]
    claim = "0.0003"
    rc, out, _ = run(capsys, "audit", str(PAPER_NET), *PAPER, "--claimed-epsilon", claim, "--json")
    assert rc == 1 and out is not None
    assert out["verdict"] == "refuted" and out["claim"] == "false"
    cx = out["counterexample"]
    x = np.array(cx["point"], dtype=float)
    lo, hi = paper_model.workspace
    assert x.shape == (3,) and np.all(lo <= x) and np.all(x <= hi)  # in the network's input order, inside Z_w
    # re-evaluate independently: plain floats, and exactly (rational network, rigorous phi_u)
    err = abs(float(paper_model.target(x[None, :])[0]) - float(paper_net.forward(x)))
    assert err > float(claim)
    assert cx["error"] > float(claim) and cx["error"] == pytest.approx(err, rel=1e-9)
    xq = [Fraction(repr(float(v))) for v in x]
    t = paper_model.target_interval(xq, xq)
    n = paper_net.forward_exact(xq)
    assert min(abs(float(t.lo) - float(n)), abs(float(t.hi) - float(n))) > float(claim)


def test_true_claim_holds_with_a_kernel_checked_proof(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = run(capsys, "audit", str(PAPER_NET), *PAPER, "--claimed-epsilon", "0.0004", "--json")
    assert rc == 0 and out is not None
    assert out["verdict"] == "verified" and out["claim"] == "holds"
    proof = out["proof"]
    assert proof["kind"] == "box_tree" and proof["kernel_checked"] and proof["kernel_leaves"] == proof["leaves"]
    assert Fraction(proof["epsilon"]) <= Fraction("0.0004")
    assert sum(1 for t in proof["epsilon_tree"] if t == -1 or isinstance(t, dict)) == proof["leaves"]


def test_claim_between_witness_and_bound_is_refined(paper_model, paper_net) -> None:  # type: ignore[no-untyped-def]
    base = audit_network(PAPER_NET, "quad1d", config="paper")
    lower, eps = base.epsilon.lower, float(Fraction(base.epsilon.epsilon))
    claim = repr(lower * (1 + 5e-5))
    assert lower < float(claim) < eps
    res = audit_network(PAPER_NET, "quad1d", config="paper", claimed_epsilon=claim)
    assert res.exit_code == 0, res.claim
    assert res.claim is not None and res.claim.proof is not None and res.claim.proof["kernel_checked"]
    assert Fraction(res.claim.proof["epsilon"]) <= Fraction(claim)
    res = audit_network(PAPER_NET, "quad1d", config="paper", claimed_epsilon=repr(lower * (1 - 1e-6)))
    assert res.exit_code == 1


def test_undecided_within_the_budget_exits_3(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = run(capsys, "audit", str(PAPER_NET), *PAPER, "--claimed-epsilon", "0.0003835", "--time-limit", "0.001",
                     "--json")
    assert rc == 3 and out is not None
    assert out["verdict"] == "inconclusive" and out["claim"] == "undecided" and "counterexample" not in out


def _strip_names(src: Path, dst: Path) -> None:
    import onnx

    m = onnx.load(str(src))
    del m.metadata_props[:]
    onnx.save(m, str(dst))


def test_onnx_and_torch_give_the_same_audit(tmp_path: Path, paper_net: ReluNetwork,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    from verify.network.onnx_io import save_onnx
    from verify.network.torch_io import network_to_torch, save_torch

    save_onnx(paper_net, tmp_path / "net.onnx")
    save_torch(paper_net, tmp_path / "net.pt")
    _strip_names(tmp_path / "net.onnx", tmp_path / "bare.onnx")
    import torch

    torch.save(network_to_torch(paper_net).state_dict(), tmp_path / "bare.pt")
    for claim in ("0.0003", "0.0004"):
        results = {}
        for f in (PAPER_NET, tmp_path / "net.onnx", tmp_path / "net.pt", tmp_path / "bare.onnx", tmp_path / "bare.pt"):
            rc, out, err = run(capsys, "audit", str(f), *PAPER, "--claimed-epsilon", claim, "--json")
            assert out is not None, err
            results[f.name] = (rc, out)
        ref_rc, ref = results[PAPER_NET.name]
        assert ref_rc == (1 if claim == "0.0003" else 0)
        for name, (rc, out) in results.items():
            assert rc == ref_rc, name
            assert strip(out) == strip(ref), name
        assert results["net.onnx"][1]["format"] == "onnx" and results["net.pt"][1]["format"] == "torch"
        assert results["net.onnx"][1]["input_names_from"] == "file"
        assert results["bare.onnx"][1]["input_names_from"] == "model"
        assert results["bare.pt"][1]["input_names_from"] == "model"


def test_inputs_inconsistent_with_the_model_exit_2(tmp_path: Path, paper_net: ReluNetwork,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    from verify.network.onnx_io import save_onnx
    from verify.network.torch_io import network_to_torch

    swapped = ReluNetwork(("z3", "z2", "v"), paper_net.weights, paper_net.biases)
    save_network(swapped, tmp_path / "swapped.json")
    save_onnx(ReluNetwork(("z1", "z3", "v"), paper_net.weights, paper_net.biases), tmp_path / "renamed.onnx")
    wide = ReluNetwork(("z1", "z2", "z3", "v"), (np.hstack([paper_net.weights[0], np.zeros((5, 1))]),)
                       + paper_net.weights[1:], paper_net.biases)
    import torch

    torch.save(network_to_torch(wide).state_dict(), tmp_path / "wide.pt")
    cases = [
        (tmp_path / "swapped.json", "inputs: expected ['z2', 'z3', 'v']"),
        (tmp_path / "renamed.onnx", "inputs: expected ['z2', 'z3', 'v']"),
        (tmp_path / "wide.pt", "the network takes 4 inputs, but 3 names were given"),
        (ROOT / "models" / "aircraft" / "network.json", "inputs: the network takes 2 inputs (z1, v)"),
        (tmp_path / "missing.onnx", "no such network file"),
    ]
    for path, message in cases:
        rc, out, err = run(capsys, "audit", str(path), *PAPER, "--json")
        assert rc == 2 and out is None, path
        assert message in err and len(err.strip().splitlines()) == 1, err
        assert str(path) in err


@pytest.mark.parametrize("claim, message", [("abc", "--claimed-epsilon: expected a finite number >= 0"),
                                            ("-1e-3", "--claimed-epsilon: expected a finite number >= 0"),
                                            ("nan", "--claimed-epsilon: expected a finite number >= 0")])
def test_bad_claim_exit_2(claim: str, message: str, capsys: pytest.CaptureFixture[str]) -> None:
    rc, _, err = run(capsys, "audit", str(PAPER_NET), *PAPER, f"--claimed-epsilon={claim}")
    assert rc == 2 and message in err


def test_library_errors_name_the_field() -> None:
    with pytest.raises(InputError, match="--time-limit: expected a positive number"):
        audit_network(PAPER_NET, "quad1d", config="paper", time_limit=0)
    with pytest.raises(InputError, match="unknown gain"):
        audit_network(PAPER_NET, "quad1d", config="paper", gain="no_such_gain")


def test_gain_level_tightness_and_report(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("matplotlib", reason="reports need matplotlib (extra 'report')")
    from verify.check import check_file

    out_dir = tmp_path / "audit"
    rc, out, err = run(capsys, "audit", str(PAPER_NET), *PAPER, "--claimed-epsilon", "0.0004", "--gain", "paper_clf",
                       "--report", str(out_dir), "--json")
    assert rc == 0 and out is not None, err
    lv = out["level"]
    assert lv["status"] == "verified" and lv["level_exact"] == "0.43298283262"  # the paper's workspace-capped level
    assert out["certified_level"] == pytest.approx(0.43298283262)
    assert 0 < out["tightness_ratio"] <= 1 and out["tightness_ratio"] == pytest.approx(
        lv["level"] / lv["exact_limit_ray_cast"])
    assert check_file(str(out_dir / "certificate.json"))["status"] == "verified"
    assert json.loads((out_dir / "audit.json").read_text())["claim"] == "holds"
    text = (out_dir / "index.html").read_text(encoding="utf-8")
    assert "Kernel verdict: VALID" in text and 'id="audit"' in text and "verify audit" in text
    for img in (out_dir).glob("fig_*.png"):
        assert f'src="{img.name}"' in text


def test_report_without_gain(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("matplotlib", reason="reports need matplotlib (extra 'report')")
    out_dir = tmp_path / "a"
    rc, _, _ = run(capsys, "audit", str(PAPER_NET), *PAPER, "--report", str(out_dir))
    assert rc == 0
    names = sorted(p.name for p in out_dir.iterdir())
    assert names == ["audit.json", "fig_epsilon.png", "fig_network.png", "index.html"]
    text = (out_dir / "index.html").read_text(encoding="utf-8")
    assert "no certificate" in text and 'id="audit"' in text


@settings(max_examples=25)
@given(st.data())
def test_network_facts_agree_with_sampling(data: st.DataObject) -> None:
    net = data.draw(networks(min_inputs=2, max_inputs=3, max_depth=2, max_width=4, max_hidden=6))
    lo, hi = data.draw(boxes(net.n_inputs))
    facts = network_facts(net, lo, hi)
    rng = np.random.default_rng(0)
    X = lo + (hi - lo) * rng.uniform(size=(400, net.n_inputs))
    y = net.forward(X)
    assert facts.vertex_min <= y.min() + 1e-9 and y.max() <= facts.vertex_max + 1e-9
    # finite differences never exceed the Lipschitz constant; the largest piece's gradient attains it
    h = 1e-7 * (hi - lo)
    G = []
    for x in X[:60]:
        G.append([(float(net.forward(np.clip(x + np.eye(net.n_inputs)[i] * h[i], lo, hi)))
                   - float(net.forward(x))) / max(h[i], 1e-300) for i in range(net.n_inputs)])
    assert np.linalg.norm(np.array(G), axis=1).max() <= facts.lipschitz * (1 + 1e-5) + 1e-6
    assert np.linalg.norm(facts.lipschitz_gradient) == pytest.approx(facts.lipschitz)
    pres = np.concatenate(net.pre_activations(X), axis=1)
    index = [(k, j) for k, w in enumerate(net.hidden_sizes) for j in range(w)]
    for pair in facts.stable_active:
        assert np.all(pres[:, index.index(pair)] >= -1e-9)
    for pair in facts.stable_inactive:
        assert np.all(pres[:, index.index(pair)] <= 1e-9)


def test_the_claim_is_checked_by_the_kernels_public_error_bound_check(paper_model, paper_net) -> None:  # type: ignore[no-untyped-def]
    """The audit's epsilon proof goes through ``check_error_bound`` on a plain claim document (no dummy
    gain, no level-0 certificate, no kernel internals); a false claim on the same tree fails its link."""
    from verify.audit import error_bound_claim, kernel_check_epsilon
    from verify.check import CheckFailure
    from verify.epsilon import certify_epsilon

    eps = certify_epsilon(paper_model, paper_net)
    doc = error_bound_claim(paper_model, paper_net, eps.epsilon, eps.tree)
    assert set(doc) == {"network", "workspace", "system", "u_bar", "u_scale", "epsilon", "epsilon_tree"}
    assert kernel_check_epsilon(paper_model, paper_net, eps.epsilon, eps.tree) == eps.leaves
    with pytest.raises(CheckFailure) as exc:
        kernel_check_epsilon(paper_model, paper_net, str(Fraction(eps.epsilon) / 2), eps.tree)
    assert exc.value.link == "epsilon"


def test_a_network_trained_for_another_model_is_refused_unless_allowed(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The network's ``model`` field names another model: one line, exit 2, before any work; with
    ``--allow-model-mismatch`` the audit runs and says so."""
    import json as _json

    from verify.cli.app import main as _main

    data = _json.loads((ROOT / "models" / "quad1d" / "network.json").read_text())
    data["model"] = "aircraft"
    net = tmp_path / "relabelled.json"
    net.write_text(_json.dumps(data))
    assert _main(["audit", str(net), "--model", "quad1d", "--json"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "trained for 'aircraft'" in err[0] and "--allow-model-mismatch" in err[0]
    assert _main(["audit", str(net), "--model", "quad1d", "--json", "--allow-model-mismatch"]) == 0
    out = _json.loads(capsys.readouterr().out)
    assert any("aircraft" in w for w in out.get("warnings", [])), out.get("warnings")
