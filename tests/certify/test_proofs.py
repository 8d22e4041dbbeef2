"""Every certificate shipped in proofs/ is re-checked by the trusted kernel, and matches the
shipped model and network it was made from."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from verify.check import check_file
from verify.model import load_model
from verify.network import load_network

ROOT = Path(__file__).resolve().parents[2]
CERTS = sorted((ROOT / "proofs").glob("*.json"))
#: one certificate of every earlier format, kept as a regression case (never regenerated)
LEGACY = sorted((ROOT / "proofs").glob("format*/*.json"))


def _config(cert: dict) -> str | None:  # type: ignore[type-arg]
    """The model configuration: ``summary.system.config`` (format 2) or ``system.config`` (format 1)."""
    info = (cert.get("summary") or {}).get("system") or cert["system"]
    return info.get("config")


def test_proofs_exist() -> None:
    assert any(p.name == "quad1d.json" for p in CERTS), "proofs/quad1d.json is missing: run `make certify`"


@pytest.mark.parametrize("path", CERTS + LEGACY, ids=[str(p.relative_to(ROOT / "proofs")) for p in CERTS + LEGACY])
def test_certificate_checks(path: Path) -> None:
    cert = json.loads(path.read_text())
    # two processes for the large ones (the verdict does not depend on it: tests/check/test_jobs.py)
    res = check_file(str(path), jobs=2)
    assert res["status"] == cert["status"]
    if cert["status"] == "verified":
        assert res["checked"]


@pytest.mark.parametrize("path", CERTS, ids=[p.name for p in CERTS])
def test_certificate_matches_shipped_model(path: Path) -> None:
    cert = json.loads(path.read_text())
    if cert.get("model") is None:
        pytest.skip("abstract problem")
    if cert.get("method") == "direct":
        model = load_model(cert["model"], config=_config(cert))
        assert cert["system"]["maps"]["phi_u"] == model.to_dict()["maps"]["phi_u"]
        return
    model = load_model(cert["model"], config=_config(cert))
    if cert["format"] == "flatcert-certificate/3":  # one network and map per input
        for c, view in zip(cert["constraints"], model.views()):
            net = load_network(view.network_path)
            assert c["network"]["layers"] == net.to_dict()["layers"], f"{path.name} is stale: re-run `make proofs`"
        assert [i["phi_u"] for i in cert["system"]["inputs"]] == [i["phi_u"] for i in model.to_dict()["inputs"]]
        return
    net = load_network(model.network_path)
    assert cert["network"]["layers"] == net.to_dict()["layers"], f"{path.name} is stale: re-run `make certify`"
    assert cert["system"]["maps"]["phi_u"] == model.to_dict()["maps"]["phi_u"]
