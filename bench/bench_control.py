"""Benchmark: the paper's Table compCost (online computation time of CLF, ERG, FMPC, qMPC) regenerated.

For each controller and case the closed loop of ``verify simulate`` is run ``--repeat`` times (true
nonlinear plant, zero-order hold, dt = 0.02 s, the default final times); the controller time per
step is measured with ``time.perf_counter`` around ``step`` only (plant integration excluded). The
table gives, per cell, the median over the repeats of the run's max and mean, the paper's numbers,
the ratio ours / paper, and whether the issue's target (mean below half the paper's) is met. The MPC
horizons (shortest feasible from x(0) + margin), prediction step and NLP settings are printed beside
the timings.

Usage::

    .venv/bin/python bench/bench_control.py [--repeat 3] [--json out.json] [--figure out.png]

``--figure`` draws the trajectories (paper Fig. CompareControllers; needs matplotlib).
Timings are wall-clock on a shared machine: noisy. Not a test.

Every run reads its certificate through the trusted kernel (:func:`verify.control.run`): a certificate
the kernel rejects stops the benchmark (exit 1, one line on stderr, nothing written); a run whose
inputs violate ``|u| <= u_bar`` is flagged in the table and makes the exit status 1.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from verify.control import NotApplicableError, run
from verify.errors import VerifyError

#: The paper's Table compCost (ms): (case, controller) -> (max, mean); None where not applicable.
PAPER: dict[tuple[int, str], tuple[float, float] | None] = {
    (1, "clf"): (8.173, 4.787), (1, "erg"): (2.038, 0.005), (1, "fmpc"): (30.218, 8.761), (1, "qmpc"): (20.359, 7.154),
    (2, "clf"): None, (2, "erg"): (2.359, 0.005), (2, "fmpc"): (54.842, 15.236), (2, "qmpc"): (46.770, 12.643),
}
ORDER = ("clf", "erg", "fmpc", "qmpc")


def _cell(case: int, controller: str, repeat: int) -> dict[str, Any]:
    means, maxes, firsts = [], [], []
    res = None
    t0 = time.perf_counter()
    for _ in range(repeat):
        try:
            res = run("quad1d", controller, case=case)
        except NotApplicableError as exc:
            return {"case": case, "controller": controller, "applicable": False, "reason": exc.reason}
        c = res.compute_ms
        means.append(c["mean"])
        maxes.append(c["max"])
        firsts.append(c["first"])
    assert res is not None
    st = res.settings
    row: dict[str, Any] = {
        "case": case, "controller": controller, "applicable": True,
        "mean_ms": statistics.median(means), "max_ms": statistics.median(maxes),
        "first_ms": statistics.median(firsts), "means_ms": means, "maxes_ms": maxes,
        "steps": int(res.u.size), "constraint_ok": res.constraint_ok, "converged": res.converged,
        "wall_s": (time.perf_counter() - t0) / repeat,
    }
    if "horizon_steps" in st:
        row["horizon"] = {"N": st["horizon_steps"], "step_s": st["prediction_step_s"], "T_p_s": st["horizon_s"],
                          "N_min": st.get("horizon_search", {}).get("shortest_feasible")}
        row["ipopt"] = st["ipopt_online"]
    paper = PAPER[(case, controller)]
    if paper is not None:
        row["paper_max_ms"], row["paper_mean_ms"] = paper
        row["ratio_mean"] = row["mean_ms"] / paper[1]
        row["ratio_max"] = row["max_ms"] / paper[0]
        row["target_met"] = row["ratio_mean"] < 0.5
    row["_result"] = res
    return row


def _fmt(v: float) -> str:
    return f"{v:.4f}" if v < 0.1 else f"{v:.3f}"


def _figure(rows: list[dict[str, Any]], path: Path) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print(f"--figure: matplotlib is not installed; {path} not written")
        return
    colors = {"clf": "tab:blue", "erg": "tab:orange", "fmpc": "tab:green", "qmpc": "tab:red"}
    fig, axes = plt.subplots(3, 2, figsize=(10, 8), sharex="col")
    for j, case in enumerate((1, 2)):
        u_bar = None
        for row in rows:
            if row["case"] != case or not row["applicable"]:
                continue
            r, name = row["_result"], row["controller"]
            kw = {"color": colors[name], "label": name.upper()}
            axes[0, j].plot(r.t, r.x[:, 0], **kw)
            axes[1, j].plot(r.t, r.x[:, 2], **kw)
            axes[2, j].step(r.t[:-1], r.u, where="post", **kw)
            if name == "erg":
                axes[0, j].plot(r.t[:-1], r.trace["r_f"], "k--", lw=0.8, label="$r_f$-RG")
            u_bar = r.u_bar
        if u_bar is not None:
            for sgn in (1, -1):
                axes[2, j].axhline(sgn * u_bar, color="k", lw=0.6, ls=":")
        axes[0, j].set_title(f"case {case}" + (" (CLF not applicable)" if case == 2 else ""))
        axes[0, j].legend(fontsize=8)
        axes[2, j].set_xlabel("t (s)")
    for i, lab in enumerate(("$x_1$ (m)", "$x_3$ (rad)", "$u$ (rad)")):
        axes[i, 0].set_ylabel(lab)
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    print(f"figure written to {path}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs per cell (the median is reported)")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--figure", type=Path, default=None)
    args = ap.parse_args(argv)
    import casadi

    print(f"Table compCost on Quad1D: {platform.python_implementation()} {platform.python_version()}, "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}, casadi {casadi.__version__}; "
          f"dt = 0.02 s, median of {args.repeat} runs")
    try:
        rows = [_cell(case, c, args.repeat) for case in (1, 2) for c in ORDER]
    except VerifyError as exc:  # CertificateRejected, or a certificate that cannot be read
        sys.stderr.write(f"bench_control: {str(exc).splitlines()[0]}; nothing written\n")
        return 1
    head = f"{'case':>4} {'ctrl':>5} | {'ours max':>9} {'ours mean':>9} | {'paper max':>9} {'paper mean':>10} | {'max ratio':>9} {'mean ratio':>10} | target | horizon / notes"
    print(head)
    print("-" * len(head))
    for r in rows:
        if not r["applicable"]:
            print(f"{r['case']:>4} {r['controller']:>5} | {'x':>9} {'x':>9} | {'x':>9} {'x':>10} | {'':>9} {'':>10} |        | not applicable: {r['reason'][:70]}")
            continue
        hz = ""
        if "horizon" in r:
            h = r["horizon"]
            hz = f"N = {h['N']} (N_min {h['N_min']}) x {h['step_s']:g} s = {h['T_p_s']:.1f} s"
        ok = "" if r["constraint_ok"] and r["converged"] else "  [constraint/convergence FAILED]"
        print(f"{r['case']:>4} {r['controller']:>5} | {_fmt(r['max_ms']):>9} {_fmt(r['mean_ms']):>9} | "
              f"{r['paper_max_ms']:>9.3f} {r['paper_mean_ms']:>10.3f} | {r['ratio_max']:>9.3f} {r['ratio_mean']:>10.3f} | "
              f"{'met' if r['target_met'] else 'MISSED':>6} | {hz}{ok}")
    ipopt = next((r["ipopt"] for r in rows if "ipopt" in r), None)
    if ipopt:
        print("NLP: multiple shooting, casadi SX, IPOPT/MUMPS exact Hessian, built once, warm-started from the shifted "
              "solution; online options: " + ", ".join(f"{k}={v}" for k, v in ipopt.items() if k not in ("print_level", "sb")))
    print("max includes the first (cold) solve of each run; ratio = ours / paper; target: mean < paper / 2")
    if args.figure:
        _figure(rows, args.figure)
    if args.json:
        args.json.write_text(json.dumps([{k: v for k, v in r.items() if k != "_result"} for r in rows], indent=1) + "\n")
    violated = [f"case {r['case']} {r['controller']}" for r in rows if r["applicable"] and not r["constraint_ok"]]
    if violated:
        sys.stderr.write(f"bench_control: input bound violated in {', '.join(violated)}\n")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
