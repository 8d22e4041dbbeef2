"""Flatness-based MPC: exact discretisation, the terminal set from the FMPC certificate, the runs."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.integrate import quad_vec
from scipy.linalg import expm

from verify.control import CertificateData, NotApplicableError
from verify.control.fmpc import FMPC, U_MARGIN, exact_discretisation

pytest.importorskip("casadi")  # the MPCs need the optional `control` extra


def test_exact_discretisation_against_quadrature(quad1d):
    A, B = np.asarray(quad1d.A, float), np.asarray(quad1d.B, float)
    Q, R, h = np.diag([10.0, 3.0, 1.0]), 10.0, 0.1
    Ad, Bd, W = exact_discretisation(A, B, Q, R, h)
    assert np.allclose(Ad, expm(A * h), atol=1e-14)
    Bq = quad_vec(lambda t: expm(A * t) @ B, 0, h, epsabs=1e-14)[0]
    assert np.allclose(Bd, Bq, atol=1e-13)
    z0, v = np.array([0.3, -1.0, 0.5]), 0.7

    def z(t):
        return expm(A * t) @ z0 + quad_vec(lambda s: expm(A * s) @ B, 0, t, epsabs=1e-14)[0].ravel() * v

    cost = quad_vec(lambda t: z(t) @ Q @ z(t) + R * v * v, 0, h, epsabs=1e-13)[0]
    zv = np.append(z0, v)
    assert zv @ W @ zv == pytest.approx(cost, rel=1e-10)


def test_terminal_set_is_the_certificates(quad1d, fmpc_cert):
    f = FMPC(quad1d, fmpc_cert, horizon=25)
    assert f.level == fmpc_cert.level and np.array_equal(f.cert.P, fmpc_cert.P)
    assert f.ocp.ubg[-1] == pytest.approx(fmpc_cert.level, rel=1e-5) and f.ocp.ubg[-1] < fmpc_cert.level


def test_unverified_fmpc_certificate_is_not_applicable(quad1d, fmpc_cert):
    from .conftest import PROOFS

    d = json.loads((PROOFS / "quad1d_fmpc.json").read_text())
    d["status"] = "inconclusive"  # the kernel then checks the structure only and proves nothing
    with pytest.raises(NotApplicableError, match="FMPC .*the kernel finds certificate 'inconclusive'"):
        FMPC(quad1d, CertificateData.from_dict(d), horizon=25)


def test_short_horizon_is_infeasible_from_case_2(quad1d, fmpc_cert):
    sol = FMPC(quad1d, fmpc_cert, horizon=8).solve_at([-10.0, -0.15, 0.0])
    assert not sol.feasible


@pytest.mark.parametrize("case", [1, 2])
def test_closed_loop(closed_loop, quad1d, fmpc_cert, case):
    r = closed_loop("fmpc", case)
    st = r.settings
    hs = st["horizon_search"]
    assert st["horizon_steps"] == hs["used"] > hs["shortest_feasible"]
    # the shortest feasible horizon really is the shortest: N_min - 1 was tried and failed
    tried = {t["N"]: t["feasible"] for t in hs["tried"]}
    assert tried[hs["shortest_feasible"]] and tried.get(hs["shortest_feasible"] - 1) is False
    assert r.constraint_ok and np.all(np.abs(r.u) <= quad1d.u_bar)
    assert r.converged
    # recursive feasibility: every solve along the run returned a feasible point, and its plan ends
    # inside the certified terminal set
    assert all(r.trace["feasible"]), [s for s in r.trace["status"] if s != "Solve_Succeeded"]
    assert max(r.trace["violation"]) <= 1e-7
    assert max(r.trace["terminal"]) <= fmpc_cert.level
    if case == 2:  # the input constraint is active on the way (the margin is what separates them)
        assert np.max(np.abs(r.u)) >= quad1d.u_bar - 2 * U_MARGIN


def test_warm_start_shift(quad1d, fmpc_cert):
    f = FMPC(quad1d, fmpc_cert, horizon=4)
    ocp = f.ocp
    # a plan whose states are x_j = j * [1, 2, 3] and inputs u_j = 10 j
    w = np.concatenate([np.r_[10.0 * j, (j + 1) * np.array([1.0, 2.0, 3.0])] for j in range(4)])
    s = ocp.shifted(w, 0.25).reshape(4, 4)
    assert s[:, 0].tolist() == [0.0, 10.0, 20.0, 30.0]
    assert np.allclose(s[:3, 1:], (np.arange(1, 4) + 0.25)[:, None] * [1, 2, 3])
    assert np.allclose(s[3, 1:], [4, 8, 12])  # held beyond the horizon
    s = ocp.shifted(w, 1.5).reshape(4, 4)
    assert s[:, 0].tolist() == [10.0, 20.0, 30.0, 30.0]
    assert np.allclose(s[:2, 1:], (np.arange(1, 3) + 1.5)[:, None] * [1, 2, 3])
