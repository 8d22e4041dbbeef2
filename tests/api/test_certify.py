"""verify.certify on objects (issue 15): the CLI's certificate byte for byte, the kernel's verdict
on loaded files, verify.check on files and objects, and the network's ``model`` field."""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import pytest

import verify
from verify.certify.certificate import write_certificate
from verify.certify.pipeline import certify_model
from verify.errors import CertificateRejected, InputError, Verdict

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "proofs" / "quad1d.json"
QUAD_NET = ROOT / "models" / "quad1d" / "network.json"


@pytest.fixture(scope="module")
def quad_cert() -> verify.Certificate:
    model = verify.load_model("quad1d")
    net = verify.load_network(QUAD_NET)
    gain = verify.load_gain(model, "paper_clf")
    return verify.certify(model, net, gain)


def test_certify_on_objects_reproduces_the_shipped_certificate(quad_cert: verify.Certificate, tmp_path: Path) -> None:
    assert quad_cert.status is Verdict.VERIFIED and quad_cert.verified
    out = tmp_path / "q.json"
    write_certificate(quad_cert.to_dict(), out)
    assert out.read_bytes() == SHIPPED.read_bytes()
    quad_cert.save(tmp_path / "saved.json")
    assert (tmp_path / "saved.json").read_bytes() == SHIPPED.read_bytes()
    shipped = json.loads(SHIPPED.read_text())
    assert quad_cert.level == Fraction(shipped["level"]) and isinstance(quad_cert.level, Fraction)
    assert quad_cert.epsilon == Fraction(shipped["epsilon"])
    assert quad_cert.reason is None
    assert quad_cert.lines[0].startswith("model quad1d, network 3-5-1 (in memory), gain paper_clf (preset)")
    assert quad_cert.lines[-1].startswith("level certified: ")
    assert "kernel_check" in quad_cert.timings


def test_to_dict_is_a_copy(quad_cert: verify.Certificate) -> None:
    d = quad_cert.to_dict()
    d["level"] = "0"
    d["network"]["layers"][0]["bias"][0] = 99.0
    assert quad_cert.to_dict()["level"] != "0"
    assert quad_cert.to_dict()["network"]["layers"][0]["bias"][0] != 99.0


def test_load_runs_the_kernel(quad_cert: verify.Certificate, tmp_path: Path) -> None:
    path = tmp_path / "q.json"
    quad_cert.save(path)
    again = verify.Certificate.load(path)
    assert again.status is Verdict.VERIFIED and again.kernel is not None and again.kernel["checked"]
    assert again.level == quad_cert.level and again.epsilon == quad_cert.epsilon
    assert again.to_dict() == json.loads(path.read_text())


def test_load_of_a_tampered_level_reports_the_kernels_rejection(quad_cert: verify.Certificate, tmp_path: Path) -> None:
    d = quad_cert.to_dict()
    d["level"] = "1.7"  # above the certified 1.68269...: the inclusion proof no longer covers E(P, c)
    path = tmp_path / "tampered.json"
    path.write_text(json.dumps(d))
    with pytest.raises(CertificateRejected, match="tampered.json: rejected by the kernel") as info:
        verify.Certificate.load(path)
    assert info.value.link and info.value.link != "structure"
    with pytest.raises(CertificateRejected) as info2:
        verify.check(d)
    assert info2.value.link == info.value.link


def test_a_status_string_is_not_trusted(quad_cert: verify.Certificate, tmp_path: Path) -> None:
    d = quad_cert.to_dict()
    d["status"] = "inconclusive"  # claims nothing: the kernel says so, whatever else the file holds
    d.pop("reason", None)
    d["reason"] = "edited"
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(d))
    loaded = verify.Certificate.load(path)
    assert loaded.status is Verdict.INCONCLUSIVE and not loaded.verified


def test_check_on_files_and_objects(quad_cert: verify.Certificate) -> None:
    res = verify.check(str(SHIPPED))
    assert res["status"] == "verified" and res["checked"]
    assert verify.check(quad_cert.to_dict())["status"] == "verified"
    assert verify.check(SHIPPED, jobs=2)["status"] == "verified"


def test_check_refuses_what_is_not_a_certificate(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": 1')
    with pytest.raises(InputError, match="bad.json"):
        verify.check(bad)
    with pytest.raises(InputError, match="no such file"):
        verify.check(tmp_path / "missing.json")
    with pytest.raises(InputError, match="certificate"):
        verify.check({"level": Fraction(1, 3)})
    with pytest.raises(InputError, match="jobs"):
        verify.check(SHIPPED, jobs=0)


def test_check_is_still_the_kernels_subpackage() -> None:
    import verify.check.kernel as kernel
    from verify.check import check_file

    assert callable(verify.check) and verify.check.check_file is check_file
    assert kernel.__name__ == "verify.check.kernel"


def _relabelled(tmp_path: Path, model: str) -> Path:
    d = json.loads(QUAD_NET.read_text())
    d["model"] = model
    path = tmp_path / "relabelled.json"
    path.write_text(json.dumps(d))
    return path


def test_a_network_trained_for_another_model_is_refused(tmp_path: Path) -> None:
    path = _relabelled(tmp_path, "aircraft")
    msg = f"{path}: model: trained for 'aircraft', certifying 'quad1d'; pass --allow-model-mismatch to use it anyway"
    with pytest.raises(InputError) as info:
        certify_model("quad1d", network_path=str(path))
    assert str(info.value) == msg
    with pytest.raises(InputError, match="trained for 'aircraft', certifying 'quad1d'; pass allow_model_mismatch=True"):
        verify.certify("quad1d", verify.load_network(path), "paper_clf")
    with pytest.raises(InputError, match=r"relabelled.json: model: trained for 'aircraft'"):
        verify.certify("quad1d", path, "paper_clf")


def test_a_mismatch_can_be_allowed(tmp_path: Path) -> None:
    path = _relabelled(tmp_path, "aircraft")
    streamed: list[str] = []
    out = certify_model("quad1d", gain_name="paper_clf", network_path=str(path), allow_model_mismatch=True,
                        epsilon_target_ratio=5.0, on_line=streamed.append)
    assert out.status is Verdict.VERIFIED
    assert any("trained for 'aircraft'; certifying 'quad1d' with it anyway" in line for line in out.lines)
    assert streamed == list(out.lines)


def test_a_network_without_the_field_is_accepted_and_lines_stream(tmp_path: Path) -> None:
    d = json.loads(QUAD_NET.read_text())
    del d["model"], d["config"]
    net = verify.ReluNetwork.from_dict(d)
    streamed: list[str] = []
    cert = verify.certify("quad1d", net, "paper_clf", epsilon_target_ratio=5.0, on_line=streamed.append)
    assert cert.verified and streamed == list(cert.lines) and not any("warning" in s for s in streamed)


def test_a_multi_input_mismatch_is_refused_before_any_work(tmp_path: Path) -> None:
    from tests.multi_input_models import write_folder

    folder = write_folder(tmp_path / "two_input")
    f = folder / "network_u2.json"
    d = json.loads(f.read_text())
    d["model"] = "quad1d"
    f.write_text(json.dumps(d))
    with pytest.raises(InputError, match=r"network_u2.json: model: trained for 'quad1d', certifying 'two_input'"):
        certify_model(str(folder))


def test_the_direct_route(tmp_path: Path) -> None:
    streamed: list[str] = []
    cert = verify.certify("quad1d", method="direct", rel_tol=0.1, on_line=streamed.append)
    assert cert.verified and cert.epsilon == 0 and cert.level > 0
    assert streamed == list(cert.lines) and "method direct" in streamed[0]
    assert verify.check(cert.to_dict())["status"] == "verified"


def test_bad_arguments_are_one_line_errors() -> None:
    model = verify.load_model("quad1d")
    net = verify.load_network(QUAD_NET)
    with pytest.raises(InputError, match="method: expected one of 'network', 'direct'"):
        verify.certify(model, net, method="exact")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="network: the direct route"):
        verify.certify(model, net, method="direct")
    with pytest.raises(InputError, match="rel_tol: applies to method='direct' only"):
        verify.certify(model, net, rel_tol=1e-2)
    with pytest.raises(InputError, match="gain: expected a Gain"):
        verify.certify(model, net, 3)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="unknown gain 'nope'"):
        verify.certify(model, net, "nope")
    with pytest.raises(InputError, match="network: expected a ReluNetwork or a file path"):
        verify.certify(model, 3, "paper_clf")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="epsilon_target_ratio"):
        verify.certify(model, net, "paper_clf", epsilon_target_ratio=0.5)
    for bad in (1.0, float("inf"), True):  # refused before any work, under the caller's keyword
        with pytest.raises(InputError, match="epsilon_target_ratio"):
            verify.certify(model, net, "paper_clf", epsilon_target_ratio=bad)
    with pytest.raises(InputError, match="on_line: expected a callable"):
        verify.certify(model, net, "paper_clf", on_line="print")  # type: ignore[arg-type]


def test_a_gain_that_fails_the_decay_condition_is_refused_before_any_work() -> None:
    model = verify.load_model("quad1d")
    good = verify.load_gain(model, "paper_clf")
    bad = verify.Gain.from_matrices([0, 0, 0], good.P_exact, good.kappa_exact, name="open_loop")
    with pytest.raises(verify.VerifyError, match="open_loop"):
        verify.certify(model, verify.load_network(QUAD_NET), bad)


def test_the_plain_functions_are_reachable_from_the_package() -> None:
    """``verify.api.certify`` / ``verify.api.check`` (what type checkers see) without importing verify.api first."""
    import subprocess
    import sys

    code = ("import verify, inspect; f = verify.api.certify; g = verify.api.check; "
            "assert inspect.isfunction(f) and inspect.isfunction(g); print('ok')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr
