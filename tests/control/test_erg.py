"""Explicit reference governor: the generated kernel against an independent reference, and the runs.

Sampling tolerance. At the samples, V_bar(x_k, r_f) <= c is guaranteed by the update rule (see
verify.control.erg); the state at the end of each held period, against the reference applied over it,
is allowed ERG_SAMPLING_TOL_REL = 1e-3 relative above c (measured: it stays below c with a margin of
about 3 %, max 1.634 against c = 1.683 in case 2).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from verify.control import ERG, CertificateData, NotApplicableError
from verify.model import load_model

ERG_SAMPLING_TOL_REL = 1e-3


def reference_step(model, cert, x, r, *, dt=0.02, lam=20.0, eta=0.2, r_d=0.0):
    """eq:ERG_integration with the squared margin, the r ODE integrated numerically (margin held)."""
    P, K, c = cert.P, cert.K, cert.level
    z = model.phi_x_inv(np.asarray(x, dtype=float))
    e1 = np.eye(3)[0]
    d = z - r * e1
    D = max(lam * (c - d @ P @ d), 0.0)
    with np.errstate(invalid="ignore"):  # DOP853's error norm is 0/0 for r within 1e-160 of r_d
        sol = solve_ivp(lambda t, y: [(r_d - y[0]) / max(abs(r_d - y[0]), eta) * D], (0, dt), [r],
                        method="DOP853", rtol=1e-12, atol=1e-14)
    r_new = float(sol.y[0, -1])
    u = float(model.phi_u(z, K @ (z - r_new * e1)))
    return u, r_new


@settings(max_examples=60, deadline=None)
@given(x=st.tuples(st.floats(-12, 12), st.floats(-3, 3), st.floats(-0.2, 0.2)), r=st.floats(-12, 12))
def test_kernel_matches_reference(x, r):
    model = load_model("quad1d")
    from verify.control import read_certificate

    from .conftest import PROOFS

    cert = read_certificate(PROOFS / "quad1d.json")
    erg = ERG(model, cert)
    erg.r = r
    u = erg.step(x)
    u_ref, r_ref = reference_step(model, cert, x, r)
    assert erg.r == pytest.approx(r_ref, abs=1e-9)
    assert u == pytest.approx(u_ref, rel=1e-9, abs=1e-12)


def test_kernel_matches_reference_next_to_the_target_reference() -> None:
    """Shrunk hypothesis example: r a tiny non-zero distance from r_d = 0 (the reference's
    integrator divided 0 by 0 there)."""
    test_kernel_matches_reference.hypothesis.inner_test(x=(0.0, 0.0, 0.0), r=1.1058196429820766e-173)


def test_initial_reference_minimises_the_margin(quad1d, clf_cert):
    erg = ERG(quad1d, clf_cert)
    x0 = [-10.0, -0.15, 0.0]
    r0 = erg.initial_reference(x0)
    grid = r0 + np.linspace(-0.1, 0.1, 2001)
    assert min(erg.V_bar(x0, r) for r in grid) >= erg.V_bar(x0, r0) - 1e-12


@pytest.mark.parametrize("case", [1, 2])
def test_closed_loop(closed_loop, quad1d, clf_cert, case):
    r = closed_loop("erg", case)
    erg = ERG(quad1d, clf_cert)
    assert r.constraint_ok and np.all(np.abs(r.u) <= quad1d.u_bar)
    assert r.converged
    rf = np.array(r.trace["r_f"])
    r0 = erg.initial_reference(r.x[0])
    # r_f moves monotonically from r_f(0) to r_d = 0 and never overshoots it
    steps = np.diff(np.concatenate([[r0], rf]))
    assert np.all(steps * np.sign(-r0) >= 0)
    assert np.all(np.abs(rf) <= abs(r0))
    assert abs(rf[-1]) <= 1e-9
    # the state stays in the level set around x_e(r_f): at the samples and at the end of each period
    c = clf_cert.level
    assert np.all(np.array(r.trace["V_bar"]) <= c)
    V_end = np.array([erg.V_bar(r.x[k + 1], rf[k]) for k in range(rf.size)])
    assert np.all(V_end <= c * (1 + ERG_SAMPLING_TOL_REL))
    # timing target of the issue (benchmark territory; here only a loose sanity bound)
    assert r.compute_ms["median"] < 0.5


def test_case_2_starts_near_the_margin(closed_loop, clf_cert):
    r = closed_loop("erg", 2)
    assert max(r.trace["V_bar"]) > 0.9 * clf_cert.level  # the governor really is active


def test_not_applicable_far_outside(quad1d, clf_cert):
    erg = ERG(quad1d, clf_cert)
    with pytest.raises(NotApplicableError, match="exceeds the certified level"):
        erg.reset([0.0, 3.0, 0.0])


def test_phi_u_depending_on_z1_is_refused(clf_cert):
    air = load_model("aircraft")
    assert "z1" in air.network_inputs
    with pytest.raises(NotApplicableError, match="phi_u depends on z1"):
        ERG(air, clf_cert)  # a property of the model, decided before the certificate is looked at


def test_unverified_certificate(quad1d):
    from .conftest import PROOFS

    d = json.loads((PROOFS / "quad1d_paper.json").read_text())
    d["status"] = "inconclusive"
    with pytest.raises(NotApplicableError, match="verified certificate; the kernel finds certificate 'inconclusive'"):
        ERG(quad1d, CertificateData.from_dict(d))


@pytest.mark.parametrize("kw, match", [({"dt": 0.0}, "dt"), ({"lam": -1.0}, "lam"), ({"eta": math.nan}, "eta")])
def test_bad_options(quad1d, clf_cert, kw, match):
    with pytest.raises(ValueError, match=match):
        ERG(quad1d, clf_cert, **kw)
