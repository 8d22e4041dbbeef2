"""Pieces shared by the ``verify`` subcommands: exit codes, the argument parser, JSON output and
the progress bar (:class:`Progress` and its mode, :func:`set_progress_mode`, re-exported from
:mod:`verify.cli.progress`), used by :mod:`verify.cli.app`, :mod:`verify.cli.simulate` and
:mod:`verify.cli.report`.

Exit codes (contracts section 5): :data:`EXIT_OK` success, :data:`EXIT_REFUTED` refuted or invalid,
:data:`EXIT_BAD_INPUT` bad input or usage, :data:`EXIT_INCONCLUSIVE` inconclusive or not applicable,
:data:`EXIT_STDOUT_CLOSED` stdout closed before the output was written.
"""

from __future__ import annotations

import argparse
import math
import json
import sys
from pathlib import Path
from typing import Any, Callable, NoReturn, TypeVar

import numpy as np

from verify.numeric.exact import exact_number_fields
from verify.cli.progress import Progress, ProgressMode, get_progress_mode, progress_shown, set_progress_mode

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_INCONCLUSIVE",
    "EXIT_NOT_APPLICABLE",
    "EXIT_OK",
    "EXIT_REFUTED",
    "EXIT_STDOUT_CLOSED",
    "Parser",
    "Progress",
    "ProgressMode",
    "add_allow_pickle",
    "add_parallel_options",
    "command",
    "emit_json",
    "exact_number_fields",
    "float_above",
    "get_progress_mode",
    "int_in",
    "json_default",
    "parallel_engine",
    "progress_shown",
    "set_progress_mode",
]

#: Success (a verified certificate, a valid check, a claim that holds, a simulation within bounds).
EXIT_OK = 0
#: Refuted or invalid (a counterexample, a certificate the kernel rejects, a violated input bound).
EXIT_REFUTED = 1
#: Bad input or usage (one line on stderr naming the file and the field).
EXIT_BAD_INPUT = 2
#: Inconclusive (a time limit, a solver in doubt).
EXIT_INCONCLUSIVE = 3
#: Not applicable (a controller from this state or with this certificate): the same code as inconclusive.
EXIT_NOT_APPLICABLE = EXIT_INCONCLUSIVE
#: Exit code when stdout is closed before the output is written (``verify certify ... | head -1``):
#: 128 + SIGPIPE, what a shell reports for a tool ended by a broken pipe. Not 0: the output (for
#: ``certify`` and ``check``, the verdict) was not delivered; not 1..3: those are verdicts.
EXIT_STDOUT_CLOSED = 141


class Parser(argparse.ArgumentParser):
    """An :class:`argparse.ArgumentParser` that reports a usage error as one line and exit code 2.

    argparse's own default is also 2; this class makes the code explicit (:data:`EXIT_BAD_INPUT`)
    and keeps the message to the single line ``PROG: error: MESSAGE``.
    """

    def error(self, message: str) -> NoReturn:
        """Print ``PROG: error: MESSAGE`` on stderr and exit with :data:`EXIT_BAD_INPUT`.

        Parameters
        ----------
        message
            The usage error, as argparse words it.
        """
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def add_allow_pickle(parser: argparse.ArgumentParser) -> None:
    """Add ``--allow-pickle`` (the subcommands that read a network file: ``regions``, ``audit``) to ``parser``."""
    parser.add_argument("--allow-pickle", action="store_true",
                        help="admit a torch file holding a pickled module (loading it runs code from the file: "
                             "trusted files only)")


def add_parallel_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--workers N`` and ``--scheduler ADDRESS`` (the engine of the tree-shaped stages,
    :mod:`verify.parallel`) to ``parser``; :func:`parallel_engine` opens what they ask for."""
    g = parser.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int_in(1, 1024), default=None, metavar="N",
                   help="run the tree-shaped stages on a local Dask cluster of N worker processes (started and "
                        "stopped by the command; needs flatcert[distributed]); the output is the same as without")
    g.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run them on the running Dask scheduler at ADDRESS (tcp://host:8786), whose workers have "
                        "this package installed; unreachable: exit 2 before any work")


def parallel_engine(args: argparse.Namespace) -> Any:
    """The engine context manager for ``--workers`` / ``--scheduler`` (in process without either)."""
    from verify.parallel import open_engine

    return open_engine(getattr(args, "workers", None), getattr(args, "scheduler", None))


_F = TypeVar("_F", bound=Callable[..., Any])

_COMMAND_DOC = """
    Parameters
    ----------
    args
        The parsed command line (:func:`build_parser`).

    Returns
    -------
    int
        The exit code (contracts section 5).{codes}
    """


def command(exit_codes: str = "") -> Callable[[_F], _F]:
    """Decorate a ``cmd_*`` function: its docstring gains the parameters and return value every subcommand shares.

    Parameters
    ----------
    exit_codes
        What each exit code means for this subcommand (one line), if it says more than the contracts.

    Returns
    -------
    callable
        The decorator (it returns the function itself).
    """

    def wrap(func: _F) -> _F:
        codes = f"\n        {exit_codes}" if exit_codes else ""
        func.__doc__ = f"{func.__doc__}\n{_COMMAND_DOC.format(codes=codes)}"
        return func

    return wrap


def int_in(lo: int, hi: int) -> Callable[[str], int]:
    """An argparse type: an integer in ``lo..hi`` (usage error, exit 2, otherwise)."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, found {text!r}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"expected an integer in {lo}..{hi}, found {text!r}")
        return v

    return parse


def float_above(bound: float) -> Callable[[str], float]:
    """An argparse type: a finite number above ``bound`` (usage error, exit 2, otherwise).

    Parameters
    ----------
    bound
        The exclusive lower limit (0 for :func:`positive_float`, 1 for a ratio above one).

    Returns
    -------
    callable
        ``text -> float``, raising :class:`argparse.ArgumentTypeError` for anything else.
    """
    what = "a positive number" if bound == 0 else f"a finite number above {bound:g}"

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, found {text!r}") from None
        if not (math.isfinite(v) and v > bound):
            raise argparse.ArgumentTypeError(f"expected {what}, found {text!r}")
        return v

    return parse


#: An argparse type: a finite positive number (usage error, exit 2, otherwise).
positive_float = float_above(0.0)


def json_default(o: object) -> Any:
    """The ``default`` hook of :func:`json.dumps` for the values a subcommand prints.

    Parameters
    ----------
    o
        A value :mod:`json` cannot serialise by itself.

    Returns
    -------
    object
        A numpy array as a list, a numpy scalar as the Python number (or bool), a path as its string.

    Raises
    ------
    TypeError
        For any other type.
    """
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def emit_json(obj: dict[str, Any], *, indent: int | None = 1, allow_nan: bool = True) -> None:
    """Write ``obj`` as one JSON document and a newline on stdout (the ``--json`` output).

    Parameters
    ----------
    obj
        The object to print; numpy values and paths are converted by :func:`json_default`.
    indent
        Indentation of :func:`json.dumps` (None: one line).
    allow_nan
        Admit NaN and infinities (not JSON); False raises :class:`ValueError` on them.
    """
    sys.stdout.write(json.dumps(obj, indent=indent, allow_nan=allow_nan, default=json_default) + "\n")
