"""The command line ``verify <subcommand>``: from the arguments to a stage's call, its output on
stdout (text or ``--json``) and an exit code.

The parser and the certificate commands (:mod:`.app`: ``regions``, ``train``, ``level``, ``check``,
``certify``), ``simulate`` (:mod:`.simulate`), ``report`` and ``audit`` (:mod:`.report`), and what
they share (:mod:`.common`: the exit codes, the argparse subclass, JSON output, the progress bar).
Exit codes: 0 success, 1 refuted/invalid, 2 bad input, 3 inconclusive/not applicable."""

from verify.cli.app import main

__all__ = ["main"]
