"""The command line ``verify <subcommand>``: the parser and the certificate commands
(:mod:`.app`), ``simulate`` (:mod:`.simulate`), ``report`` and ``audit`` (:mod:`.report`).
Exit codes: 0 success, 1 refuted/invalid, 2 bad input, 3 inconclusive/not applicable."""

from verify.cli.app import main

__all__ = ["main"]
