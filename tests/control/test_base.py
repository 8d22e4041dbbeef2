"""Certificates are read exactly, never recomputed; unverified ones make a controller inapplicable."""

from __future__ import annotations

import json
from fractions import Fraction

import pytest

from verify.control import CertificateData, NotApplicableError, read_certificate
from verify.errors import DimensionError, InputError

from .conftest import PROOFS


def test_numbers_are_the_exact_decimals(clf_cert):
    raw = json.loads((PROOFS / "quad1d.json").read_text())
    assert clf_cert.level_exact == Fraction(raw["level"])
    assert clf_cert.P_exact[2][2] == Fraction(raw["P"][2][2])
    assert clf_cert.kappa_exact == Fraction("0.01")
    assert clf_cert.status == "verified" and clf_cert.gain_name == "paper_clf"
    # the float level is rounded down: a test against it is inside the certified set
    assert Fraction(clf_cert.level) <= clf_cert.level_exact
    assert clf_cert.level == pytest.approx(1.6827, abs=1e-4)


def test_fmpc_certificate_is_for_the_fmpc_gain(fmpc_cert):
    assert fmpc_cert.verified and fmpc_cert.gain_name == "fmpc"
    assert [float(k) for k in fmpc_cert.K_exact] == pytest.approx([-1.0, -2.41421356237, -2.41421356237])


def _cert(**over):
    d = {"P": [["1", "0"], ["0", "1"]], "K": ["-1", "-1"], "kappa": "0.1", "level": "1/3", "status": "verified"}
    d.update(over)
    return d


def test_ratio_strings_and_json_numbers():
    c = CertificateData.from_dict(_cert(level="1/3", kappa=0.1))
    assert c.level_exact == Fraction(1, 3) and c.kappa_exact == Fraction(1, 10)


@pytest.mark.parametrize(
    "over, err, match",
    [
        ({"level": "abc"}, InputError, "level: expected a decimal"),
        ({"level": None}, InputError, "level: expected a number"),
        ({"P": [["1"]]}, DimensionError, "P: expected shape 2x2"),
        ({"K": []}, DimensionError, "K: expected a non-empty list"),
        ({"status": "maybe"}, InputError, "status: expected verified"),
    ],
)
def test_malformed_certificates(over, err, match):
    with pytest.raises(err, match=match):
        CertificateData.from_dict(_cert(**over))


def test_missing_key_and_bad_file(tmp_path):
    d = _cert()
    del d["level"]
    with pytest.raises(InputError, match="missing key 'level'"):
        CertificateData.from_dict(d)
    p = tmp_path / "c.json"
    p.write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        read_certificate(p)
    with pytest.raises(InputError, match="cannot read"):
        read_certificate(tmp_path / "missing.json")


def test_unverified_certificate_is_not_applicable():
    c = CertificateData.from_dict(_cert(status="inconclusive"))
    with pytest.raises(NotApplicableError, match="status 'inconclusive'"):
        c.require_verified("the ERG")
