"""Output paths: checked before any work starts, written atomically.

A command that writes a file (``certify --out``, ``train --out``) or a directory (``report --out``,
``audit --report``) calls :func:`check_output_file` or :func:`check_output_dir` first, so that a
path that cannot be written fails in milliseconds (exit 2, one line naming the option and the
path) instead of after the whole pipeline. :func:`atomic_write_text` writes a temporary file in the
target's directory and renames it over the target (``os.replace``, atomic on POSIX); the temporary
file is removed on any failure, so no partial file is ever left.
"""

from __future__ import annotations

import os
import secrets
import stat
from pathlib import Path

from verify.errors import InputError

__all__ = ["check_output_file", "check_output_dir", "atomic_write_text", "temp_path"]


def _existing_ancestor(p: Path) -> Path:
    """The nearest ancestor of ``p`` that exists (``p`` itself excluded)."""
    anc = p.absolute().parent
    while not os.path.lexists(anc) and anc != anc.parent:
        anc = anc.parent
    return anc


def _check_creatable_in(p: Path, option: str) -> None:
    """``p`` does not exist (or is about to be replaced): its nearest existing ancestor must be a
    directory in which we may create entries."""
    anc = _existing_ancestor(p)
    if not anc.is_dir():
        raise InputError(f"{option} {p}: cannot be created: {anc} is not a directory")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise InputError(f"{option} {p}: cannot be created: no write permission in {anc}")


def check_output_file(path: str | Path, *, option: str = "--out") -> Path:
    """Validate the path of a file to be written; return it as a :class:`~pathlib.Path`.

    The path must not be an existing directory or a non-regular file (a device, a pipe: an atomic
    rename would replace the device node itself), and its directory must exist or be creatable,
    with write permission.

    Raises
    ------
    InputError
        One line naming ``option`` and the path, e.g. ``--out out/: is a directory``.
    """
    if str(path) == "":
        raise InputError(f"{option}: expected a file path, found an empty string")
    p = Path(path)
    if os.path.lexists(p):
        st = os.stat(p) if p.exists() else os.lstat(p)
        if stat.S_ISDIR(st.st_mode):
            raise InputError(f"{option} {p}: is a directory (expected a file path)")
        if not stat.S_ISREG(st.st_mode):
            raise InputError(f"{option} {p}: exists and is not a regular file")
        if not os.access(p.absolute().parent, os.W_OK | os.X_OK):
            raise InputError(f"{option} {p}: cannot be replaced: no write permission in {p.absolute().parent}")
        return p
    _check_creatable_in(p, option)
    return p


def check_output_dir(path: str | Path, *, option: str = "--out") -> Path:
    """Validate a directory to be written into (created if missing); return it as a Path.

    Raises
    ------
    InputError
        The path is an existing file, or it cannot be created, or it is not writable.
    """
    if str(path) == "":
        raise InputError(f"{option}: expected a directory path, found an empty string")
    p = Path(path)
    if p.exists():
        if not p.is_dir():
            raise InputError(f"{option} {p}: exists and is not a directory")
        if not os.access(p, os.W_OK | os.X_OK):
            raise InputError(f"{option} {p}: no write permission in the directory")
        return p
    if os.path.lexists(p):  # a dangling symbolic link
        raise InputError(f"{option} {p}: is a broken symbolic link")
    _check_creatable_in(p, option)
    return p


def temp_path(target: Path) -> Path:
    """A fresh hidden name beside ``target`` for its temporary file."""
    return target.with_name(f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")


def atomic_write_text(path: str | Path, text: str, *, option: str = "--out") -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically: a temporary file in the same directory,
    then ``os.replace``. The temporary file never survives a failure (or an interrupt).

    Raises
    ------
    InputError
        The file cannot be written (one line naming ``option``, the path and the OS reason).
    """
    p = Path(path)
    tmp: Path | None = None
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        tmp = temp_path(p)
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, p)
        tmp = None
    except OSError as exc:
        raise InputError(f"{option} {p}: cannot write ({exc.strerror or type(exc).__name__})") from None
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass
