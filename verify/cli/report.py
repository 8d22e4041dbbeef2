"""The ``report`` and ``audit`` subcommands, for :mod:`verify.cli.app` to wire in.

``add_report_parser(sub)`` / ``cmd_report(args)`` and ``add_audit_parser(sub)`` / ``cmd_audit(args)``
follow the conventions of :mod:`verify.cli.app`: ``--json`` prints one JSON object on stdout, bad input
raises :class:`verify.errors.VerifyError` (the caller prints one line and exits 2; a certificate the
trusted kernel rejects raises :class:`verify.errors.CertificateRejected`: exit 1, nothing written), and
the return value is the exit code (contracts section 5); :func:`verify.cli.app.main` runs them, with its
error handling.
"""

from __future__ import annotations

import argparse
import json
import shlex
from pathlib import Path
from typing import TYPE_CHECKING, Any

from verify.cli.common import EXIT_OK, add_allow_pickle, command, emit_json, positive_float

if TYPE_CHECKING:  # pragma: no cover
    from verify.audit import AuditResult

__all__ = ["add_audit_parser", "add_report_parser", "cmd_audit", "cmd_report"]


def _emit(obj: dict[str, Any]) -> None:
    emit_json(obj, indent=1)


# ----------------------------------------------------------------------------------------------
# verify report
# ----------------------------------------------------------------------------------------------
def add_report_parser(sub: Any) -> argparse.ArgumentParser:
    """Add ``verify report CERT.json --out DIR`` to an argparse subparsers object."""
    r = sub.add_parser("report", help="write the HTML certificate report (index.html + PNG figures)",
                       description="Run the trusted kernel on the certificate, then write DIR/index.html with its "
                                   "figures as PNG files beside it, readable offline: the summary, the kernel's verdict, "
                                   "the paper's figures regenerated from the certificate, the error-bound proof at a "
                                   "glance and the tightness ratio. A certificate with several inputs (flatcert-certificate/3) "
                                   "gets a section per input (network, epsilon and its witness, tightened bound, which "
                                   "input binds the level); for n > 3 or several inputs, slices and projections of the "
                                   "certified ellipsoid through the witness of the level replace the drawings of Z_K. A "
                                   "certificate the kernel rejects is refused (exit 1, nothing written); an inconclusive "
                                   "one is reported as such.")
    r.add_argument("certificate", help="certificate JSON file")
    r.add_argument("--out", required=True, metavar="DIR", help="report directory (created; index.html and fig_*.png replaced)")
    r.add_argument("--simulations", metavar="FILE",
                   help="controller simulations (JSON) for the comparison section (default: DIR/../simulations.json "
                        "when it exists; skipped otherwise)")
    r.add_argument("--sweep", metavar="DIR", help="a verify sweep output folder: adds its figure and table")
    r.add_argument("--json", action="store_true", help="print one JSON object (what was written)")
    r.set_defaults(func=cmd_report)
    return r


@command()
def cmd_report(args: argparse.Namespace) -> int:
    """Run ``verify report``: write the HTML certificate report."""
    from verify.files.outpaths import check_output_dir
    from verify.report.render import report_certificate

    check_output_dir(args.out, option="--out")  # before any work: a path that cannot be written fails now
    if args.simulations is not None:
        from verify.files.jsonio import read_json

        read_json(args.simulations, what="simulations file")  # strict: fails now, naming the file and field
    if args.sweep is not None:
        from pathlib import Path

        from verify.files.jsonio import read_json

        sp = Path(args.sweep)
        read_json(sp / "sweep.json" if sp.is_dir() else sp, what="sweep file")  # strict: fails now, naming the file
    res = report_certificate(args.certificate, args.out, simulations=args.simulations, sweep=args.sweep)
    k = res.kernel or {}
    verdict = "valid" if k.get("valid") else str(k.get("status", "inconclusive"))
    if args.json:
        d = res.to_dict()
        d["verdict"] = verdict
        _emit(d)
    else:
        print(f"wrote {res.index} with {len(res.figures)} figures ({', '.join(res.figures)}) in "
              f"{res.timings.get('total', 0):.1f} s; kernel verdict: {verdict}")
        for name, why in res.skipped.items():
            if name != "controllers":
                print(f"  not shown: {name}: {why}")
    return EXIT_OK


# ----------------------------------------------------------------------------------------------
# verify audit
# ----------------------------------------------------------------------------------------------
def add_audit_parser(sub: Any) -> argparse.ArgumentParser:
    """Add ``verify audit NETWORK --model MODEL ...`` to an argparse subparsers object."""
    a = sub.add_parser("audit", help="audit of a trained network (JSON, ONNX or torch), or a folder of them, against a model",
                       description="Inputs consistent with the model, regions, stable and dead neurons, exact output "
                                   "range and Lipschitz constant over the workspace, certified epsilon with witness; "
                                   "a claimed epsilon is proven or refuted with a re-evaluated counterexample. Exit 0: "
                                   "no claim or the claim holds; 1: the claim is false; 2: bad input; 3: undecided. "
                                   "NETWORK may be a folder: every *.json, *.onnx, *.pt and *.pth file directly in it "
                                   "(sorted by name, not recursive, names starting with a dot skipped) is audited with "
                                   "the same options and the same claim, one task per network on --workers/--scheduler; "
                                   "a table (or --json: {model, networks, summary}) with one row per file. A file that "
                                   "cannot be audited is a row with its one-line error and the batch goes on. The "
                                   "folder's exit code is the most severe of the rows' codes (each the code of "
                                   "verify audit FILE) in the order 1 (a claim is false), 2 (a file was not audited), "
                                   "3 (a claim is undecided), 0.")
    a.add_argument("network", help="network file: JSON, ONNX (.onnx) or torch (.pt/.pth); or a folder of them")
    a.add_argument("--model", required=True, help="shipped model name (quad1d, aircraft) or a model folder")
    a.add_argument("--config", help="named configuration of the model (its workspace is used)")
    a.add_argument("--claimed-epsilon", metavar="E", help="a claimed bound of |phi_u/u_scale - network| on the workspace "
                                                          "(for a folder: one claim that every network must meet)")
    a.add_argument("--gain", metavar="NAME", help="gain preset: also the largest certified level and the tightness ratio")
    a.add_argument("--time-limit", type=positive_float, default=120.0, metavar="S",
                   help="seconds for deciding the claim (default 120; a positive number; per network for a folder); "
                        "running out is undecided (exit 3), never a claim that holds")
    a.add_argument("--report", metavar="DIR", help="also write an HTML report (with --gain: of the certificate, "
                                                    "written beside it as certificate.json) and audit.json; for a "
                                                    "folder, DIR/audit.json (the batch) and one report per audited "
                                                    "network in DIR/NAME_SUFFIX (net.json: DIR/net_json)")
    add_allow_pickle(a)
    a.add_argument("--allow-model-mismatch", action="store_true",
                   help="audit a network whose `model` field names another model (default: refuse, exit 2)")
    a.add_argument("--json", action="store_true", help="print one JSON object")
    from verify.cli.common import add_parallel_options

    add_parallel_options(a)
    a.set_defaults(func=cmd_audit)
    return a


def _audit_command(args: argparse.Namespace, network: str | None = None, report: str | None = None) -> str:
    parts = ["verify", "audit", str(args.network if network is None else network), "--model", str(args.model)]
    for flag, val in (("--config", args.config), ("--claimed-epsilon", args.claimed_epsilon), ("--gain", args.gain),
                      ("--report", args.report if report is None else report)):
        if val is not None:
            parts += [flag, str(val)]
    return " ".join(shlex.quote(p) for p in parts)


@command("0 no claim or the claim holds, 1 the claim is false, 3 undecided; for a folder the most severe of its "
         "rows' codes in the order 1, 2 (a file not audited), 3, 0.")
def cmd_audit(args: argparse.Namespace) -> int:
    """Run ``verify audit``: audit a network file (or every network file of a folder) against a model
    (and write its report with ``--report``)."""
    from verify.audit import audit_network
    from verify.files.outpaths import check_output_dir

    if Path(args.network).is_dir():
        return _audit_folder(args)
    if args.report:
        check_output_dir(args.report, option="--report")  # before the audit, which may take minutes
    from verify.cli.common import Progress, parallel_engine

    with parallel_engine(args) as engine, Progress("auditing") as bar:
        res = audit_network(args.network, args.model, config=args.config, claimed_epsilon=args.claimed_epsilon,
                            gain=args.gain, time_limit=args.time_limit, allow_pickle=args.allow_pickle, engine=engine,
                            progress=bar.stage, allow_model_mismatch=args.allow_model_mismatch)
    out = res.to_dict()
    if args.report:
        out["report"] = _write_audit_report(res, out, args)
    if args.json:
        _emit(out)
    else:
        for line in res.lines():
            print(line)
        if args.report:
            print(f"wrote {out['report']}")
    return res.exit_code


def _report_folder_name(file_name: str) -> str:
    """The sub-folder of ``--report DIR`` for a network file of a batch: its name with the dot of
    its suffix made an underscore (``net.json`` -> ``net_json``; one-to-one on the names of a folder,
    whose network files all end in one of the network suffixes)."""
    p = Path(file_name)
    return f"{p.stem}_{p.suffix[1:]}"


def _audit_folder(args: argparse.Namespace) -> int:
    """``verify audit FOLDER``: every network file of the folder, one row each (:func:`verify.audit.audit_folder`)."""
    from verify.audit import audit_folder, network_files
    from verify.cli.common import Progress, parallel_engine
    from verify.errors import InputError
    from verify.files.outpaths import check_output_dir

    files = network_files(args.network)  # a folder without network files fails now, before any work
    if args.report:
        out_dir = check_output_dir(args.report, option="--report")
        if out_dir.resolve() == Path(args.network).resolve():
            raise InputError(f"--report {args.report}: is the audited folder (its audit.json would be read as a "
                             f"network by the next audit): give another folder")
        for f in files:  # every report folder is checked before the audits, which may take minutes
            check_output_dir(out_dir / _report_folder_name(f.name), option="--report")
    with parallel_engine(args) as engine, Progress("auditing") as bar:
        batch = audit_folder(args.network, args.model, config=args.config, claimed_epsilon=args.claimed_epsilon,
                             gain=args.gain, time_limit=args.time_limit, allow_pickle=args.allow_pickle,
                             allow_model_mismatch=args.allow_model_mismatch, engine=engine,
                             progress=bar.counter("networks", "networks"), stage_progress=bar.stage, files=files)
    out = batch.to_dict()
    if args.report:
        out_dir = Path(args.report)
        for row, d in zip(batch.rows, out["networks"]):
            if row.result is not None:
                sub = out_dir / _report_folder_name(row.file)
                single = {k: v for k, v in d.items() if k not in ("file", "exit_code")}  # as verify audit FILE
                d["report"] = _write_audit_report(row.result, single, args, out_dir=sub, network=row.path)
        out["report"] = str(out_dir / "audit.json")
        from verify.files.outpaths import atomic_write_text

        atomic_write_text(out_dir / "audit.json", json.dumps(out, indent=1) + "\n", option="--report")
    if args.json:
        _emit(out)
    else:
        for line in batch.lines():
            print(line)
        if args.report:
            print(f"wrote {out['report']} and {sum(1 for r in batch.rows if r.result is not None)} reports in {args.report}")
    return batch.exit_code


def _write_audit_report(res: AuditResult, audit: dict[str, Any], args: argparse.Namespace, *,
                        out_dir: Path | None = None, network: str | None = None) -> str:
    from verify.report.data import subject_from_audit, subject_from_certificate
    from verify.report.render import display_path, write_report

    # the command that writes this report alone (for a folder's row: the row's file and sub-folder)
    cmd = _audit_command(args, network=network, report=None if out_dir is None else str(out_dir))
    out_dir = Path(args.report) if out_dir is None else out_dir
    network = str(args.network) if network is None else network
    files = {"audit.json": json.dumps(audit, indent=1) + "\n"}
    if res.level is not None and res.level.certificate:
        cert = dict(res.level.certificate)
        text = json.dumps(cert, indent=1, sort_keys=True) + "\n"
        files["certificate.json"] = text
        subject = subject_from_certificate(json.loads(text), source="certificate.json",
                                           path=display_path(out_dir / "certificate.json"))
        result = write_report(subject, out_dir, cert_text=text, audit=audit, audit_command=cmd, extra_files=files,
                              title=f"Audit report: {Path(network).name} against {res.model}",
                              ray=res.level.ray)
    else:
        subject = subject_from_audit(res)
        result = write_report(subject, out_dir, cert_text=None, audit=audit, audit_command=cmd, extra_files=files,
                              title=f"Audit report: {Path(network).name} against {res.model}")
    return str(result.index)
