"""The trusted kernel that re-validates certificates (standard library + python-flint only).

See :mod:`verify.check.kernel` for the links it checks. Nothing in this subpackage imports the
modules that produce certificates.
"""

from .kernel import CheckFailure, check_certificate, load_exact

__all__ = ["CheckFailure", "check_certificate", "load_exact", "check_file"]


def check_file(path: str) -> dict:  # type: ignore[type-arg]
    """Read and check a certificate file. Raises ``OSError``/``ValueError`` if it cannot be read
    as JSON and :class:`CheckFailure` if a link fails."""
    with open(path, encoding="utf-8") as fh:
        text = fh.read()
    return check_certificate(load_exact(text))
