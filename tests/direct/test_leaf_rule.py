"""The direct route closes an inside leaf only where the trusted kernel's rule accepts it.

Regression of ``verify certify maglev --method direct`` ending inconclusive: the toolkit's
enclosure (interval endpoints, symbolic gradient) closed boxes as inside that the kernel's rule
(``arb`` balls, forward-mode gradient) rejects, e.g. ``proof.direct_tree[2243]`` of the
``--rel-tol 1e-2`` run. Here: the rule's document is the certificate's, the named boxes are
rejected, and on maglev boxes near ``phi_u = -u_bar`` the search's decision implies the kernel's
(checked with a kernel instance built from the certificate path's own document)."""

from __future__ import annotations

import json
from fractions import Fraction
from typing import Any

import numpy as np
import pytest
from flint import ctx

from verify.certify.certificate import assemble
from verify.check import CheckFailure, load_exact
from verify.check.kernel import PREC, DirectCertificate, exact
from verify.direct import DirectProblem, KernelInsideRule
from verify.direct.leafrule import rule_document
from verify.gains import Gain, load_model_and_gain
from verify.model import FlatModel

#: Boxes (lower, upper) of maglev with the default gain that the toolkit's enclosure closes as
#: inside and the kernel rejects: the first one is ``proof.direct_tree[2243]`` of the rejected
#: certificate (``--rel-tol 1e-2``), the others were found by sampling elongated boxes near the
#: boundary of E(P, 3.54) where phi_u is close to -u_bar.
REJECTED = [
    ([-0.076904296875, -0.1181640625, 0.333984375], [-0.05126953125, -0.05908203125, 0.66796875]),
    ([0.10205078125, -0.2806396484375, -0.0626220703125], [0.2041015625, -0.2787933349609375, -0.05218505859375]),
    ([0.0, -0.029541015625, -0.694061279296875], [0.10205078125, 0.0, -0.6888427734375]),
    ([0.0, -0.0147705078125, -0.75146484375], [0.10205078125, 0.0, -0.66796875]),
]


class _NoNetwork:
    def to_dict(self) -> dict[str, Any]:
        return {}


@pytest.fixture(scope="module")
def maglev() -> tuple[FlatModel, Gain]:
    return load_model_and_gain("maglev")


def certificate_document(model: FlatModel, gain: Gain) -> dict[str, Any]:
    """A direct certificate as ``verify certify --method direct`` assembles it (empty proof)."""
    cert = assemble(model=model, network=_NoNetwork(), gain=gain, workspace=([], []), epsilon="0",
                    epsilon_lower=None, level="1", level_upper=None, status="verified", proof={}, summary={})
    cert["network"] = None
    cert["workspace"] = None
    cert["method"] = "direct"
    return cert


@pytest.fixture(scope="module")
def kernel(maglev: tuple[FlatModel, Gain]) -> DirectCertificate:
    """The kernel's reading of the certificate path's own document (not of :func:`rule_document`)."""
    with ctx.workprec(PREC):
        return DirectCertificate(load_exact(json.dumps(certificate_document(*maglev))))


def kernel_accepts(cert: DirectCertificate, lo: Any, hi: Any) -> bool:
    with ctx.workprec(PREC):
        try:
            cert.direct_leaf(7, [Fraction(float(x)) for x in lo], [Fraction(float(x)) for x in hi],
                             {"kind": "inside"}, exact(cert.u_bar))
        except CheckFailure as exc:
            assert exc.link == "direct" and "proof.direct_tree[7]" in str(exc)
            return False
    return True


@pytest.mark.parametrize("name", ["maglev", "quad1d"])
def test_rule_document_is_the_certificates(name: str) -> None:
    model, gain = load_model_and_gain(name)
    doc, cert = rule_document(model, gain), certificate_document(model, gain)
    for key in ("format", "method", "model", "system", "u_bar", "u_scale", "epsilon", "A", "B", "K", "P", "kappa"):
        assert json.dumps(doc[key], sort_keys=True) == json.dumps(cert[key], sort_keys=True), key


@pytest.mark.parametrize("box", REJECTED, ids=[f"box{i}" for i in range(len(REJECTED))])
def test_named_boxes_stay_open(box: tuple[list[float], list[float]], maglev: tuple[FlatModel, Gain],
                               kernel: DirectCertificate) -> None:
    D = DirectProblem(*maglev)
    lo, hi = (np.array(b) for b in box)
    enc, _, _ = D.box_enclosure(lo, hi)
    assert enc is not None and D.inside(enc)  # the toolkit's enclosure alone would close it (the bug)
    assert not kernel_accepts(kernel, lo, hi)
    assert not D.kernel_inside(lo, hi)
    inside, pm, mags = D.inside_leaf(lo, hi)
    assert not inside
    assert pm is not None and mags is not None and np.all(np.isfinite(mags))  # what the split needs


def _near_boundary_boxes(D: DirectProblem, count: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Dyadic sub-boxes of the root box of E(P, 3.54), 2..13 bisections per coordinate, around
    points of the ellipsoid's boundary where phi_u is smallest (closest to -u_bar = -12)."""
    rng = np.random.default_rng(seed)
    rlo, rhi = D.root_box(3.54)
    S = rng.normal(size=(4000, D.n))
    S *= np.sqrt(3.54) / np.linalg.norm(S, axis=1)[:, None]
    Z = np.linalg.solve(D.cholesky.T, S.T).T  # z'Pz = 3.54
    worst = Z[np.argsort(D.phi_float(Z))[:count]]
    out = []
    for z in worst:
        w = (rhi - rlo) * 2.0 ** -rng.integers(2, 14, size=D.n)
        lo = rlo + np.floor((z - rlo) / w) * w
        out.append((lo, lo + w))
    return out


def test_inside_leaf_implies_the_kernels_rule(maglev: tuple[FlatModel, Gain], kernel: DirectCertificate) -> None:
    D = DirectProblem(*maglev)
    seen = {"closed": 0, "kernel_only_rejects": 0, "kernel_only_accepts": 0}
    for lo, hi in _near_boundary_boxes(D, 600, seed=1):
        k = kernel_accepts(kernel, lo, hi)
        assert D.kernel_inside(lo, hi) == k  # the bridge is the kernel's rule, exactly
        inside = D.inside_leaf(lo, hi)[0]
        assert not inside or k  # never claims what the kernel rejects
        enc, _, _ = D.box_enclosure(lo, hi)
        toolkit = enc is not None and D.inside(enc)
        assert inside == (toolkit and k)
        seen["closed"] += inside
        seen["kernel_only_rejects"] += toolkit and not k
        seen["kernel_only_accepts"] += k and not toolkit
    # the sample exercises both rules and the discrepancy that made the certificate fail
    assert seen["closed"] > 100 and seen["kernel_only_rejects"] >= 1, seen


def test_rule_rejects_an_unreadable_model(maglev: tuple[FlatModel, Gain], monkeypatch: pytest.MonkeyPatch) -> None:
    model, gain = maglev
    from verify.direct import leafrule

    def broken(m: FlatModel, g: Gain) -> dict[str, Any]:
        doc = rule_document(m, g)
        doc["system"] = dict(doc["system"], maps=dict(doc["system"]["maps"], phi_u="z1 +"))
        return doc

    monkeypatch.setattr(leafrule, "rule_document", broken)
    from verify.errors import InputError

    with pytest.raises(InputError, match="maglev.*kernel cannot read"):
        KernelInsideRule(model, gain)


#: A coarse gap: about 3,200 boxes. With the toolkit's enclosure alone the kernel rejected this
#: run's certificate at the first named box (``proof.direct_tree[511]``), as at 1e-2 and 1e-3.
MAGLEV_REL_TOL = 0.2


def test_maglev_direct_route_verified() -> None:
    """``verify certify maglev --method direct`` (coarse gap): the trusted kernel accepts the
    certificate, and its inside leaves include none of the named boxes."""
    from verify.certify.direct import certify_direct_model
    from verify.check import check_certificate

    out = certify_direct_model("maglev", rel_tol=MAGLEV_REL_TOL)
    cert = out.certificate
    assert out.status.value == "verified", cert.get("reason")
    summary = check_certificate(load_exact(json.dumps(cert)))  # again, on the exact JSON
    assert summary["status"] == "verified" and summary["direct_leaves"] == cert["summary"]["leaves"]["total"]
    from verify.certify.boxtree import decode_box_tree

    tree, root = cert["proof"]["direct_tree"], cert["proof"]["direct_root"]
    lo0, hi0 = (np.array([float(Fraction(x)) for x in root[k]]) for k in ("lower", "upper"))
    boxes = decode_box_tree([t if isinstance(t, int) else -1 for t in tree], lo0, hi0)
    kinds = [t["kind"] for t in tree if isinstance(t, dict)]
    inside = {(tuple(a), tuple(b)) for a, b, k in zip(boxes.lower.tolist(), boxes.upper.tolist(), kinds) if k == "inside"}
    assert len(kinds) == len(boxes.lower) and inside
    assert not inside & {(tuple(a), tuple(b)) for a, b in REJECTED}
    level, refuted = Fraction(cert["level"]), Fraction(cert["level_upper"]["value"])
    assert 0 < level < refuted and level >= Fraction(1 - MAGLEV_REL_TOL) * refuted * Fraction(999, 1000)
