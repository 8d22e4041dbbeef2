"""Errors and verdicts.

Every error the toolkit raises on bad input derives from :class:`VerifyError` and also from the
builtin that fits (``ValueError``, ``FileNotFoundError``...), so that callers can catch either.
Messages name the file or field, what was expected and what was found; the CLI prints them as one
line and exits with code 2.
"""

from __future__ import annotations

import enum


class VerifyError(Exception):
    """Base class of every error raised by the toolkit on bad input or an ill-posed problem."""


class InputError(VerifyError, ValueError):
    """Input that cannot be read as what it claims to be (malformed file, unknown name, NaN)."""


class DimensionError(InputError):
    """An array or list of the wrong shape."""


class IllPosedError(VerifyError, ValueError):
    """Well-formed input describing a problem that has no meaningful answer
    (P not positive definite, workspace missing the origin, epsilon too large...)."""


class DomainError(IllPosedError):
    """A map (e.g. phi_u) is undefined somewhere it must be evaluated."""


class CertificateRejected(VerifyError, ValueError):
    """A certificate that the trusted kernel rejects (a link fails): nothing may use it.
    The CLI prints the one-line message (file and failed link) and exits with code 1."""

    def __init__(self, message: str, *, link: str = "") -> None:
        super().__init__(message)
        self.link = link


class SolverError(VerifyError, RuntimeError):
    """A solver failed in a way that is neither a proof nor a refutation."""


class Verdict(str, enum.Enum):
    """Outcome of a verification question. Only a proof gives VERIFIED."""

    VERIFIED = "verified"
    REFUTED = "refuted"
    INCONCLUSIVE = "inconclusive"


def first_line(exc: BaseException) -> str:
    """The first line of an error's message (its class name if empty), at most 500 characters: what a
    command prints on stderr."""
    text = str(exc).strip()
    line = text.splitlines()[0] if text else type(exc).__name__
    return line if len(line) <= 500 else line[:497] + "..."


def exit_code(exc: VerifyError) -> int:
    """The command-line exit code of a toolkit error (contracts section 5): 3 for a solver in doubt
    (:class:`SolverError`, inconclusive), 1 for a certificate the kernel rejects
    (:class:`CertificateRejected`), 2 for bad input or an ill-posed problem (any other)."""
    if isinstance(exc, SolverError):
        return 3
    if isinstance(exc, CertificateRejected):
        return 1
    return 2


def check_shape(name: str, found: tuple[int, ...], expected: tuple[int | None, ...]) -> None:
    """Raise :class:`DimensionError` unless ``found`` matches ``expected`` (``None`` = any)."""
    ok = len(found) == len(expected) and all(e is None or e == f for f, e in zip(found, expected))
    if not ok:
        exp = "x".join("*" if e is None else str(e) for e in expected)
        got = "x".join(str(f) for f in found) if found else "scalar"
        raise DimensionError(f"{name}: expected shape {exp}, found {got}")
