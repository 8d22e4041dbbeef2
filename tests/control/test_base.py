"""Certificates are checked by the kernel, then read exactly, never recomputed; inconclusive ones make a
controller inapplicable, rejected ones are refused."""

from __future__ import annotations

import dataclasses
import json
import math
from fractions import Fraction

import pytest

from verify.control import CertificateData, NotApplicableError, read_certificate
from verify.errors import CertificateRejected, InputError

from .conftest import PROOFS


def test_numbers_are_the_exact_decimals(clf_cert):
    raw = json.loads((PROOFS / "quad1d.json").read_text())
    assert clf_cert.level_exact == Fraction(raw["level"])
    assert clf_cert.P_exact[2][2] == Fraction(raw["P"][2][2])
    assert clf_cert.kappa_exact == Fraction("0.01")
    assert clf_cert.status == "verified" and clf_cert.verified and clf_cert.gain_name == "paper_clf"
    assert clf_cert.verdict["checked"] is True  # the kernel's verdict, not the file's status string
    # the float level is rounded down: a test against it is inside the certified set
    assert Fraction(clf_cert.level) <= clf_cert.level_exact
    assert clf_cert.level == pytest.approx(1.6827, abs=1e-4)


def test_fmpc_certificate_is_for_the_fmpc_gain(fmpc_cert):
    assert fmpc_cert.verified and fmpc_cert.gain_name == "fmpc"
    assert [float(k) for k in fmpc_cert.K_exact] == pytest.approx([-1.0, -2.41421356237, -2.41421356237])


PAPER = PROOFS / "quad1d_paper.json"  # small (0.2 s for the kernel): the certificate the tests mutate


def _cert(**over):
    d = json.loads(PAPER.read_text())
    d.update(over)
    return d


def test_ratio_strings_and_json_numbers():
    q = Fraction(_cert()["level"])
    c = CertificateData.from_dict(_cert(level=f"{q.numerator}/{q.denominator}", kappa=0.01))
    assert c.level_exact == q and c.kappa_exact == Fraction(1, 100) and c.verified
    # a JSON-number level reaches us rounded to a double: it is taken one ulp lower (still certified)
    f = float(q)
    c = CertificateData.from_dict(_cert(level=f))
    assert c.level == math.nextafter(f, -math.inf) and c.level_exact < Fraction(repr(f))


@pytest.mark.parametrize(
    "over, match",
    [
        ({"level": "abc"}, "level"),
        ({"level": None}, "level"),
        ({"P": [["1"]]}, "P"),
        ({"K": []}, "K"),
        ({"status": "maybe"}, "status"),
    ],
)
def test_malformed_certificates(over, match):
    with pytest.raises(InputError, match=match):
        CertificateData.from_dict(_cert(**over))


def test_missing_key_and_bad_file(tmp_path):
    d = _cert()
    del d["level"]
    with pytest.raises(InputError, match="level"):
        CertificateData.from_dict(d)
    with pytest.raises(InputError, match="expected a JSON object"):
        CertificateData.from_dict([])  # type: ignore[arg-type]
    p = tmp_path / "c.json"
    p.write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        read_certificate(p)
    with pytest.raises(InputError, match="cannot read"):
        read_certificate(tmp_path / "missing.json")


def test_unverified_certificate_is_not_applicable():
    c = CertificateData.from_dict(_cert(status="inconclusive"))
    assert c.status == "inconclusive" and not c.verified
    with pytest.raises(NotApplicableError, match="kernel finds certificate 'inconclusive'"):
        c.require_verified("the ERG")


# ------------------------------------------------------------------------------------------------
# the trust boundary: nothing but a kernel-checked certificate becomes a CertificateData
# ------------------------------------------------------------------------------------------------
def test_no_certificate_data_without_the_kernel(clf_cert):
    with pytest.raises(TypeError, match="run the trusted kernel"):
        CertificateData(path=None, model="quad1d", status="verified", verdict={"status": "verified", "checked": True},
                        gain_name=None, system=None, P_exact=((Fraction(1),),), K_exact=(Fraction(-1),),
                        kappa_exact=Fraction(1), level_exact=Fraction(1))
    # nor by replacing a checked one's numbers or status
    for change in ({"level_exact": Fraction(5)}, {"status": "verified", "verdict": {"status": "verified"}},
                   {"K_exact": (Fraction(0),) * 3}):
        with pytest.raises(TypeError, match="run the trusted kernel"):
            dataclasses.replace(clf_cert, **change)
    assert dataclasses.replace(clf_cert, path=None).level == clf_cert.level  # the where is not sealed


@pytest.mark.parametrize("mutate, link", [
    (lambda d: d.update(level="5"), "faces"),  # status still says "verified"
    (lambda d: d["proof"]["inclusion_tree"][3]["y"].__setitem__(2, 1.0), "inclusion"),  # a broken multiplier
    (lambda d: d.update(kappa="1"), "gain"),  # the decay condition fails
])
def test_a_verified_status_string_with_a_broken_proof_is_refused(tmp_path, mutate, link):
    d = _cert()
    mutate(d)
    assert d["status"] == "verified"
    with pytest.raises(CertificateRejected, match=f"rejected by the kernel: {link}") as exc:
        CertificateData.from_dict(d)
    assert exc.value.link == link
    p = tmp_path / "tampered.json"
    p.write_text(json.dumps(d))
    with pytest.raises(CertificateRejected, match=f"{p}: rejected by the kernel: {link}"):
        read_certificate(p)


def test_a_certificate_is_used_only_for_its_system(quad1d):
    from verify.model import load_model

    c = CertificateData.from_dict(_cert())
    c.require_model(quad1d)  # the paper configuration: another workspace, the same plant and bound
    with pytest.raises(InputError, match="certificate for model 'quad1d', not 'aircraft'|K has 3 entries"):
        c.require_model(load_model("aircraft"))


def test_gain_name_from_summary_or_format_1():
    from verify.control.base import certificate_gain_name

    assert certificate_gain_name({"summary": {"gain": {"name": "a"}}, "gain": {"name": "b"}}) == "a"
    assert certificate_gain_name({"summary": {}, "gain": {"name": "b"}}) == "b"
    assert certificate_gain_name({"summary": {"gain": "c"}}) == "c"
    assert certificate_gain_name({}) is None


def test_a_format_1_certificate_is_still_usable(quad1d):
    old = PROOFS / "format1" / "quad1d_paper.json"
    if not old.is_file():
        pytest.skip("no format-1 regression certificate")
    c = read_certificate(old)
    assert c.verified and c.gain_name == "paper_clf"  # the top-level gain of format 1
    c.require_model(quad1d)
