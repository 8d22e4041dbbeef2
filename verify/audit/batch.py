"""The audit of a folder of networks as one batch, :func:`audit_folder` (``verify audit FOLDER``).

Every network file of the folder (:func:`network_files`: ``*.json``, ``*.onnx``, ``*.pt``,
``*.pth``, sorted by name, not recursive) is audited by :func:`verify.audit.audit_network` with the
same options, one engine task per network (:mod:`verify.parallel`: on a Dask engine the networks run
in parallel; results come back in name order, the same on any engine). What does not depend on the
network -- the model, the gain preset, the claim, the time limit, the folder itself -- is checked
before any work, and a mistake there is one error for the whole batch. A network that cannot be
audited (unreadable, inputs that are not the model's, phi_u undefined, a solver in doubt) is a row
of the batch with its one-line error, and the batch goes on.

Exit code of the batch (:func:`batch_exit_code`): each row has the exit code ``verify audit FILE``
would give for its file alone (0 no claim or it holds, 1 the claim is false, 2 the file cannot be
audited, 3 undecided); the batch exits with the most severe of them, in the order 1, 2, 3, 0. A
false claim is never hidden by another row; a file that was not audited at all ranks above an
undecided claim, so a pipeline that tolerates "undecided" (3) still fails on a broken file.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import astuple, dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

from verify.audit.claim import CLAIM_TIME_LIMIT, parse_claim
from verify.audit.result import AuditResult
from verify.errors import InputError, Verdict, VerifyError, exit_code, first_line
from verify.numeric.exact import exact_str
from verify.parallel import Engine, InProcess, Shared

logger = logging.getLogger(__name__)

#: The suffixes of the network files of a folder (compared in lower case); other files are ignored.
NETWORK_SUFFIXES = (".json", ".onnx", ".pt", ".pth")
#: The batch's exit codes from the most to the least severe (see the module docstring).
EXIT_PRECEDENCE = (1, 2, 3, 0)
#: A row's outcome (the keys of :meth:`BatchResult.summary`, in this order).
OUTCOMES = ("no_claim", "holds", "false", "undecided", "error")

__all__ = ["EXIT_PRECEDENCE", "NETWORK_SUFFIXES", "OUTCOMES", "BatchResult", "BatchRow", "audit_folder",
           "batch_exit_code", "network_files"]


def network_files(folder: str | Path) -> list[Path]:
    """The network files of a folder, sorted by name.

    Parameters
    ----------
    folder : str or Path
        The folder.

    Returns
    -------
    list of Path
        ``folder / name`` for every regular file (or link to one) directly in ``folder`` whose suffix
        is one of :data:`NETWORK_SUFFIXES` (any case) and whose name does not start with a dot
        (editors' and writers' temporary files), sorted by name (code point order). Sub-folders
        are not searched.

    Raises
    ------
    InputError
        ``folder`` is not a readable folder, or it holds no network file.
    """
    p = Path(folder)
    if not p.is_dir():
        raise InputError(f"{p}: not a folder")
    try:
        names = sorted(e.name for e in p.iterdir()
                       if not e.name.startswith(".") and e.suffix.lower() in NETWORK_SUFFIXES and e.is_file())
    except OSError as exc:
        raise InputError(f"{p}: cannot list the folder ({exc.strerror or exc})") from None
    if not names:
        raise InputError(f"{p}: no network file (*.json, *.onnx, *.pt, *.pth) in the folder")
    return [p / n for n in names]


def batch_exit_code(codes: Iterable[int]) -> int:
    """The exit code of a batch from the exit codes of its rows: the first of
    :data:`EXIT_PRECEDENCE` (1, 2, 3, 0) that occurs.

    Parameters
    ----------
    codes : iterable of int
        Each row's exit code (0, 1, 2 or 3).

    Returns
    -------
    int
        1 if any row is 1 (a false claim), else 2 if any row is 2 (a network not audited), else 3
        if any row is 3 (undecided), else 0 (also for no rows).

    Raises
    ------
    ValueError
        A code that is not one of 0, 1, 2, 3.
    """
    seen = set(codes)
    bad = seen - set(EXIT_PRECEDENCE)
    if bad:
        raise ValueError(f"exit codes: expected 0, 1, 2 or 3, found {sorted(bad)}")
    return next((c for c in EXIT_PRECEDENCE if c in seen), 0)


@dataclass(frozen=True)
class BatchRow:
    """One network of a batch: its audit, or the error that stopped it.

    Attributes
    ----------
    file : str
        The file's name in the folder.
    path : str
        The path it was read from (``FOLDER/name``).
    result : AuditResult or None
        The audit (None when it failed).
    error : str or None
        The one-line error (None when audited).
    error_exit : int
        The exit code ``verify audit FILE`` gives for that error: 2 bad input or an ill-posed
        problem, 3 a solver in doubt, 1 a certificate the kernel rejected (0 without an error).
    """

    file: str
    path: str
    result: AuditResult | None
    error: str | None = None
    error_exit: int = 0

    def __post_init__(self) -> None:
        if (self.result is None) == (self.error is None):
            raise ValueError("BatchRow: give exactly one of result and error")
        if self.error is not None and self.error_exit not in (1, 2, 3):
            raise ValueError(f"BatchRow.error_exit: expected 1, 2 or 3 with an error, found {self.error_exit!r}")

    @property
    def exit_code(self) -> int:
        """The exit code of ``verify audit FILE`` for this file alone."""
        return self.error_exit if self.result is None else self.result.exit_code

    @property
    def outcome(self) -> str:
        """One of :data:`OUTCOMES`: ``error``, ``no_claim`` or the claim's ``holds``/``false``/``undecided``."""
        if self.result is None:
            return "error"
        v = self.result.verdict
        return {None: "no_claim", Verdict.VERIFIED: "holds", Verdict.REFUTED: "false",
                Verdict.INCONCLUSIVE: "undecided"}[v]

    @property
    def seconds(self) -> float:
        """Seconds of the audit (the sum of its stages' timings; 0 for an error)."""
        return 0.0 if self.result is None else float(sum(self.result.timings.values()))

    def to_dict(self) -> dict[str, Any]:
        """The row of ``verify audit FOLDER --json``.

        Returns
        -------
        dict
            ``{"file": name}``, then the object ``verify audit FILE --json`` prints for the file
            (:meth:`AuditResult.to_dict`), then ``"exit_code"``; for an error
            ``{"file", "network", "error", "exit_code"}``.
        """
        if self.result is None:
            return {"file": self.file, "network": self.path, "error": self.error, "exit_code": self.exit_code}
        return {"file": self.file, **self.result.to_dict(), "exit_code": self.exit_code}


@dataclass(frozen=True)
class BatchResult:
    """What :func:`audit_folder` found: one row per network file, in name order.

    Attributes
    ----------
    folder : str
        The folder audited.
    model : str
        The model's name.
    config : str or None
        The model's named configuration.
    claimed_epsilon : str or None
        The claim every network was held to (exact spelling), or None.
    gain : str or None
        The gain preset of the certified level, or None.
    rows : tuple of BatchRow
        One per network file, in name order.
    seconds : float
        Wall-clock seconds of the batch.
    """

    folder: str
    model: str
    config: str | None
    claimed_epsilon: str | None
    gain: str | None
    rows: tuple[BatchRow, ...]
    seconds: float = 0.0

    @property
    def exit_code(self) -> int:
        """The batch's exit code (:func:`batch_exit_code` of the rows' codes)."""
        return batch_exit_code(r.exit_code for r in self.rows)

    def summary(self) -> dict[str, int]:
        """Counts per outcome.

        Returns
        -------
        dict
            ``"networks"`` (rows), then one count per :data:`OUTCOMES` key (they add up to the
            rows), then ``"exit_code"``.
        """
        out = {"networks": len(self.rows)}
        for key in OUTCOMES:
            out[key] = sum(1 for r in self.rows if r.outcome == key)
        out["exit_code"] = self.exit_code
        return out

    def to_dict(self) -> dict[str, Any]:
        """The ``verify audit FOLDER --json`` object.

        Numbers follow the command line's JSON rule (:mod:`verify.cli.app`): the claim is a float
        with its exact spelling beside it as ``claimed_epsilon_exact``.

        Returns
        -------
        dict
            ``folder``, ``model``, ``config``, the claim and the gain when given, ``networks`` (the
            rows, :meth:`BatchRow.to_dict`), ``summary`` (:meth:`summary`) and ``seconds``.
        """
        d: dict[str, Any] = {"folder": self.folder, "model": self.model, "config": self.config}
        if self.claimed_epsilon is not None:
            d["claimed_epsilon"] = float(Fraction(self.claimed_epsilon))
            d["claimed_epsilon_exact"] = self.claimed_epsilon
        if self.gain is not None:
            d["gain"] = self.gain
        d["networks"] = [r.to_dict() for r in self.rows]
        d["summary"] = self.summary()
        d["seconds"] = self.seconds
        return d

    def lines(self) -> list[str]:
        """The text output of ``verify audit FOLDER``: a header, a table with one line per network,
        the errors, warnings and counterexamples, and the summary.

        Returns
        -------
        list of str
            The lines, numbers written as a reader writes them.
        """
        claim = self.claimed_epsilon is not None
        gain = self.gain is not None
        head = f"model {self.model}" + (f" (config {self.config})" if self.config else "")
        head += f"; {len(self.rows)} network file{'s' if len(self.rows) != 1 else ''} in {self.folder}"
        if claim:
            head += f"; claimed epsilon {self.claimed_epsilon}"
        if gain:
            head += f"; gain {self.gain}"
        width = max(4, *(len(r.file) for r in self.rows))
        cols = [f"{'file':<{width}}", f"{'layers':>12}", f"{'regions':>7}", f"{'epsilon':>14}"]
        if claim:
            cols.append(f"{'claim':>9}")
        if gain:
            cols += [f"{'level':>14}", f"{'ratio':>7}"]
        cols.append(f"{'seconds':>8}")
        header = " ".join(cols)
        out = [head, header, "-" * len(header)]
        notes: list[str] = []
        for r in self.rows:
            res = r.result
            if res is None:
                out.append(f"{r.file:<{width}} error (exit {r.error_exit}): {r.error}")
                continue
            cells = [f"{r.file:<{width}}", f"{'-'.join(map(str, res.layer_sizes)):>12}", f"{res.facts.regions:>7}",
                     f"{res.epsilon.epsilon:>14}"]
            if claim:
                cells.append(f"{r.outcome.upper():>9}")
            if gain:
                lv = res.level
                level = "-" if lv is None or lv.level_exact is None else lv.level_exact
                ratio = "-" if lv is None or lv.tightness_ratio is None else f"{lv.tightness_ratio:.4f}"
                cells += [f"{level:>14}", f"{ratio:>7}"]
            cells.append(f"{r.seconds:8.2f}")
            out.append(" ".join(cells))
            if res.claim is not None and res.claim.counterexample is not None:
                cx = res.claim.counterexample
                at = ", ".join(f"{n} = {float(x):.10g}" for n, x in zip(res.inputs, cx["point"]))
                notes.append(f"{r.file}: counterexample {at}: error {cx['error']:.9g}")
            if res.level is not None and res.level.level is None:
                notes.append(f"{r.file}: no certified level ({res.level.status}: {res.level.reason})")
            notes += [f"{r.file}: warning: {w}" for w in res.warnings]
        out += notes
        s = self.summary()
        counts = ", ".join(f"{s[k]} {k.replace('_', ' ')}" for k in OUTCOMES if s[k])
        out.append(f"summary: {s['networks']} networks ({counts}); exit {s['exit_code']}")
        return out


@dataclass(frozen=True)
class _BatchSetup:
    """What every network's task needs (plain data: it travels to the workers)."""

    model_arg: str
    config: str | None
    claimed_epsilon: str | None
    gain: str | None
    time_limit: float
    kernel: bool
    allow_pickle: bool
    allow_model_mismatch: bool


def _audit_row(setup: _BatchSetup, path: str, *, engine: Engine | None = None,
               progress: Callable[[str, float], None] | None = None) -> BatchRow:
    """Audit one network of the batch; an error that ``verify audit FILE`` reports with an exit code
    becomes the row's error."""
    from verify.audit.run import audit_network

    name = Path(path).name
    try:
        res = audit_network(path, setup.model_arg, config=setup.config, claimed_epsilon=setup.claimed_epsilon,
                            gain=setup.gain, time_limit=setup.time_limit, kernel=setup.kernel,
                            allow_pickle=setup.allow_pickle, engine=engine, progress=progress,
                            allow_model_mismatch=setup.allow_model_mismatch)
    except VerifyError as exc:  # the exit code and line verify audit FILE would give (3 inconclusive, 1, 2)
        return BatchRow(name, path, None, first_line(exc), exit_code(exc))
    return BatchRow(name, path, res)


def _audit_task(setup: _BatchSetup, path: str) -> BatchRow:
    """One network of the batch, as an engine task (any process; its stages run in that process)."""
    return _audit_row(setup, path)


def audit_folder(folder: str | Path, model_arg: str | Path, *, config: str | None = None,
                 claimed_epsilon: str | float | Fraction | None = None, gain: str | None = None,
                 time_limit: float = CLAIM_TIME_LIMIT, kernel: bool = True, allow_pickle: bool = False,
                 allow_model_mismatch: bool = False, engine: Engine | None = None,
                 progress: Callable[[int, int], None] | None = None,
                 stage_progress: Callable[[str, float], None] | None = None,
                 files: Sequence[Path] | None = None) -> BatchResult:
    """Audit every network file of a folder against a model (see :mod:`verify.audit.batch`).

    Parameters
    ----------
    folder : str or Path
        The folder (its network files: :func:`network_files`).
    files : sequence of Path, optional
        The folder's network files as :func:`network_files` listed them already (the command line
        lists them once, to check the report folders before any work); default: listed here.
    model_arg : str or Path
        A shipped model name or a model folder (a single-input model).
    config : str or None
        The model's named configuration (its workspace is used).
    claimed_epsilon : str, float, Fraction or None
        One claimed error bound that every network is held to (see :func:`verify.audit.parse_claim`).
    gain : str or None
        A gain preset of the model: each network's certified level and tightness ratio.
    time_limit : float
        Seconds for deciding the claim, per network.
    kernel : bool
        Re-check a box-tree proof of the claim with the trusted kernel.
    allow_pickle : bool
        Admit torch files holding a pickled module (loading one runs code from the file).
    allow_model_mismatch : bool
        Audit networks whose metadata ``model`` names another model (default: their rows are errors).
    engine : Engine or None
        Where the networks are audited, one task per network (default in process, one after the
        other). A folder of one network runs its audit here, with its tree stages on ``engine``, as
        ``verify audit FILE`` does. The rows are the same on any engine (their timings aside).
    progress : callable or None
        Called as ``progress(done, total)`` (networks) as audits finish.
    stage_progress : callable or None
        Called as ``progress(stage, fraction)`` by the stages of an audit run in this process (see
        :func:`verify.audit.audit_network`); never by audits on other processes.

    Returns
    -------
    BatchResult
        One row per network file, in name order.

    Raises
    ------
    InputError, IllPosedError
        Before any work: not a folder or no network file in it, an unknown or multi-input model, a
        bad claim or time limit, an unknown gain preset.
    """
    from verify.model import load_model

    t0 = time.perf_counter()
    if not (isinstance(time_limit, (int, float)) and math.isfinite(time_limit) and time_limit > 0):
        raise InputError(f"--time-limit: expected a positive number of seconds, found {time_limit!r}")
    claim = None if claimed_epsilon is None else exact_str(parse_claim(claimed_epsilon))
    files = network_files(folder) if files is None else list(files)
    model = load_model(model_arg, config=config)
    if model.m > 1:
        raise InputError(f"--model: verify audit takes a single-input model; {model.name} has {model.m} inputs "
                         f"(certify its networks together with verify certify {model.name})")
    if gain is not None:
        from verify.gains.presets import load_model_and_gain

        load_model_and_gain(str(model_arg), config=config, gain_name=gain)  # an unknown preset fails now
    setup = _BatchSetup(str(model_arg), config, None if claimed_epsilon is None else str(claimed_epsilon), gain,
                        float(time_limit), kernel, allow_pickle, allow_model_mismatch)
    paths = [str(p) for p in files]
    eng = engine if engine is not None else InProcess()
    if len(paths) == 1:
        rows = [_audit_row(setup, paths[0], engine=eng, progress=stage_progress)]
        if progress is not None:
            progress(1, 1)
    elif isinstance(eng, InProcess):
        rows = []
        for k, p in enumerate(paths):
            rows.append(_audit_row(setup, p, progress=stage_progress))
            if progress is not None:
                progress(k + 1, len(paths))
    else:
        rows = eng.map(_audit_task, Shared(_BatchSetup, *astuple(setup)), paths, progress=progress)
    for r in rows:
        logger.info("%s: %s", r.file, r.error if r.error is not None else r.outcome)
    return BatchResult(str(folder), model.name, model.config, claim, gain, tuple(rows), time.perf_counter() - t0)
