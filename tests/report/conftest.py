"""Fixtures of the report tests: reports rendered once per session (they take a few seconds each)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from verify.report import ReportResult, report_certificate

ROOT = Path(__file__).resolve().parent.parent.parent
PAPER_CERT = ROOT / "proofs" / "quad1d_paper.json"
CHROMIUM = Path("/usr/bin/chromium")


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "browser: renders a report in headless Chromium (needs /usr/bin/chromium; "
                                       "`make report-check` installs it)")


@pytest.fixture(scope="session")
def paper_report(tmp_path_factory: pytest.TempPathFactory) -> tuple[ReportResult, Path]:
    """The report of the shipped paper-configuration certificate (small box tree, every figure)."""
    out = tmp_path_factory.mktemp("paper") / "report"
    return report_certificate(PAPER_CERT, out), out


@pytest.fixture(scope="session")
def aircraft_certificate(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A certificate of the aircraft model (2-D flat space), certified in-process."""
    from verify.certify.certificate import write_certificate
    from verify.certify.pipeline import certify_model

    outcome = certify_model("aircraft")
    path = tmp_path_factory.mktemp("aircraft") / "aircraft.json"
    write_certificate(outcome.certificate, path)
    return path


@pytest.fixture()
def paper_cert_copy(tmp_path: Path) -> Path:
    dst = tmp_path / "cert.json"
    shutil.copy(PAPER_CERT, dst)
    return dst


def load(path: Path) -> dict:  # type: ignore[type-arg]
    return json.loads(path.read_text())
