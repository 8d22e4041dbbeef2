"""The trusted kernel that re-validates certificates (standard library + python-flint only).

See :mod:`verify.check.kernel` for the claim a certificate makes and the links it checks. Nothing in
this subpackage imports the modules that produce certificates.

Failures are :class:`CheckFailure` with a ``link``: ``"structure"`` means the input cannot be read
as a certificate (exit 2); any other link means the mathematics does not hold (exit 1).
"""

from collections.abc import Callable

from .kernel import CheckFailure, LeafRules, check_certificate, check_error_bound, load_exact

__all__ = ["CheckFailure", "LeafRules", "check_certificate", "check_error_bound", "load_exact", "check_file", "read_file"]


def read_file(path: str) -> bytes:
    """A certificate file's bytes; a file that cannot be read is a ``structure`` failure naming it
    (a directory, a missing file, an OS error)."""
    try:
        with open(path, "rb") as fh:
            return fh.read()
    except IsADirectoryError:
        raise CheckFailure("structure", f"{path}: is a directory, not a certificate file") from None
    except FileNotFoundError:
        raise CheckFailure("structure", f"{path}: no such file") from None
    except OSError as exc:
        raise CheckFailure("structure", f"{path}: cannot read ({exc.strerror or exc})") from None


def check_file(path: str, jobs: int = 1, progress: Callable[[int, int], None] | None = None) -> dict:  # type: ignore[type-arg]
    """Read and check a certificate file. Raises :class:`CheckFailure` (link ``"structure"`` for a
    file that cannot be read as a certificate, naming the file) or returns the kernel's summary.
    ``jobs`` > 1 checks the leaves of large trees in that many worker processes (same verdict;
    see :func:`check_certificate`); ``progress(done_leaves, total_leaves)`` is told how far the
    check is (it cannot change the verdict)."""
    data = load_exact(read_file(path), path)
    try:
        return check_certificate(data, jobs=jobs, progress=progress)
    except CheckFailure as exc:
        if exc.link == "structure" and not str(exc).startswith(f"structure: {path}"):
            raise CheckFailure("structure", f"{path}: {str(exc).split(': ', 1)[1]}") from None
        raise
