"""Assembling, writing and reading certificates (contracts section 3) with exact numbers.

A certificate states exact objects: every number is written as a decimal string or a ``"p/q"``
ratio (or a JSON number, which denotes the decimal it spells). The producer computes in doubles and
leaves the margins that make the written claim true; :mod:`verify.check` re-validates it.
"""

from __future__ import annotations

import json
import math
from decimal import ROUND_CEILING, ROUND_FLOOR, Decimal, localcontext
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Protocol, Sequence

import numpy as np

from verify import __version__
from verify.epsilon.claim import NETWORK_CLAIM_KEYS, SYSTEM_INFORMATIONAL
from verify.numeric.exact import exact_str

if TYPE_CHECKING:  # pragma: no cover
    from verify.gains import Gain
    from verify.model import FlatModel


class NetworkRecord(Protocol):
    """What :func:`assemble` needs of a network: its JSON network format (a
    :class:`~verify.network.ReluNetwork`, or the direct method's empty record)."""

    def to_dict(self) -> dict[str, Any]:
        """The network in the JSON network format (contracts section 1).

        Returns
        -------
        dict
            ``inputs``, ``layers`` and informational fields.
        """
        ...


FORMAT = "flatcert-certificate/2"


#: The certified level is the computed optimum times (1 - LEVEL_BACKOFF), rounded down: the room
#: that lets floating-point multipliers prove it exactly. Larger is safer, smaller is tighter.
LEVEL_BACKOFF = 1e-7
#: level_upper witness: the optimum's point scaled by (1 + this) so that it violates exactly.
UPPER_SCALE = 1e-9


def round_decimal(x: float, digits: int, *, up: bool) -> str:
    """``x`` rounded outward (up or down) to ``digits`` significant decimal digits, as a string;
    the result is a bound of the exact binary value of ``x`` in the direction asked."""
    if x == 0 or not math.isfinite(x):
        return "0" if x == 0 else str(x)
    d = Decimal(x)  # exact binary value
    with localcontext() as ctx:
        ctx.prec = digits
        ctx.rounding = ROUND_CEILING if up else ROUND_FLOOR
        r = +d
    s = format(r, "f")
    if "." in s:
        s = s.rstrip("0").rstrip(".")
    return s


def matrix_str(M: Sequence[Sequence[Fraction]]) -> list[list[str]]:
    """A matrix of exact numbers spelled exactly (:func:`~verify.numeric.exact.exact_str`).

    Parameters
    ----------
    M
        Rows of rationals.

    Returns
    -------
    list of list of str
        The certificate's form of the matrix.
    """
    return [[exact_str(v) for v in row] for row in M]


def write_certificate(cert: Mapping[str, Any], path: str | Path) -> None:
    """Write atomically, with sorted keys, so that equal inputs give byte-identical files
    (a temporary file beside the target, removed on any failure; see :mod:`verify.files.outpaths`)."""
    from verify.files.outpaths import atomic_write_text

    atomic_write_text(Path(path), json.dumps(cert, indent=1, sort_keys=True) + "\n")


def assemble(
    *,
    model: FlatModel | None,
    network: NetworkRecord,
    gain: Gain,
    workspace: tuple[Sequence[Fraction], Sequence[Fraction]],
    epsilon: str,
    epsilon_lower: Mapping[str, Any] | None,
    level: str,
    level_upper: Mapping[str, Any] | None,
    status: str,
    proof: Mapping[str, Any],
    summary: Mapping[str, Any],
    counterexample: Mapping[str, Any] | None = None,
    reason: str | None = None,
) -> dict[str, Any]:
    """The certificate dictionary (contracts section 3) from the pieces computed by ``certify``."""
    n = gain.n
    A = [[1 if j == i + 1 else 0 for j in range(n)] for i in range(n)]
    B = [[1 if i == n - 1 else 0] for i in range(n)]
    net_full = network.to_dict()
    net = {k: net_full[k] for k in NETWORK_CLAIM_KEYS if k in net_full}
    net_info = {k: v for k, v in net_full.items() if k not in NETWORK_CLAIM_KEYS and k != "training"}
    system = None if model is None else model.to_dict()
    system_info = {} if system is None else {k: system.pop(k) for k in SYSTEM_INFORMATIONAL if k in system}
    info: dict[str, Any] = dict(summary)
    info["gain"] = {"name": gain.name, "kind": gain.kind, "objective": gain.objective, "notes": list(gain.notes)}
    info["tools"] = {"flatcert": __version__}
    if net_info:
        info["network"] = net_info
    if system_info:
        info["system"] = system_info
    cert: dict[str, Any] = {
        "format": FORMAT,
        "model": None if model is None else model.name,
        "system": system,
        "network": net,
        "workspace": {"lower": [exact_str(v) for v in workspace[0]], "upper": [exact_str(v) for v in workspace[1]]},
        "u_bar": exact_str(model.u_bar_exact) if model is not None else None,
        "u_scale": exact_str(model.u_scale_exact) if model is not None else "1",
        "epsilon": epsilon,
        "epsilon_lower": epsilon_lower,
        "A": A,
        "B": B,
        "K": [exact_str(v) for v in gain.K_exact],
        "P": matrix_str(gain.P_exact),
        "kappa": exact_str(gain.kappa_exact),
        "level": level,
        "level_upper": level_upper,
        "status": status,
        "proof": dict(proof),
        "summary": info,
    }
    return attach_outcome(cert, info, counterexample, reason)


def level_upper_witness(z: np.ndarray, P: np.ndarray) -> dict[str, Any]:
    """The ``level_upper`` witness: the point ``z`` (already scaled past the optimum by
    :data:`UPPER_SCALE`) and a value rounded up above its z'Pz."""
    return {"value": round_decimal(float(z @ P @ z) * (1 + 1e-12), 12, up=True), "point": point_str(z)}


def attach_outcome(cert: dict[str, Any], info: dict[str, Any], counterexample: Mapping[str, Any] | None,
                   reason: str | None) -> dict[str, Any]:
    """Add a refutation's counterexample (its ``violation``, informational, goes to ``info``, the
    summary) and a non-verified status's reason to ``cert``; returns ``cert``."""
    if counterexample is not None:
        cx = dict(counterexample)
        if "violation" in cx:
            info["counterexample_violation"] = cx.pop("violation")
        cert["counterexample"] = cx
    if reason is not None:
        cert["reason"] = reason
    return cert


def point_str(z: np.ndarray) -> list[str]:
    """A point as the shortest decimals that read back as the same doubles (each denotes that
    decimal exactly in a certificate)."""
    return [repr(float(v)) for v in z]


# ------------------------------------------------------------------------------------------------
# reading a certificate for use: the kernel first, always
# ------------------------------------------------------------------------------------------------
def check_text(text: str | bytes, where: str) -> Mapping[str, Any]:
    """Run the trusted kernel on a certificate's exact JSON text and return its verdict.

    Raises
    ------
    InputError
        The text cannot be read as a certificate (link ``structure``): exit 2; the message starts with ``where``.
    CertificateRejected
        The kernel rejects it (a link fails): exit 1; the message names ``where`` and the link.
    """
    from verify.check import CheckFailure, check_certificate, load_exact
    from verify.errors import CertificateRejected, InputError

    try:
        return check_certificate(load_exact(text, where))
    except CheckFailure as exc:
        if exc.link == "structure":
            msg = str(exc).split(": ", 1)[1]  # without the link name; the reader already names ``where``
            raise InputError(msg if msg.startswith(where) else f"{where}: {msg}") from None
        raise CertificateRejected(f"{where}: rejected by the kernel: {exc}", link=exc.link) from None


#: Verdicts of :func:`checked_text` by sha256 of the text, and how many it keeps (certificates are large).
_CHECKED: dict[str, tuple[bytes, dict[str, Any]]] = {}
_CHECKED_MAX = 16


def checked_text(text: str | bytes, where: str) -> tuple[dict[str, Any], dict[str, Any]]:
    """:func:`check_text`, memoised per sha256 of the text (the kernel is deterministic, so the
    same bytes give the same verdict; failures are not memoised). Returns ``(data, verdict)``: a
    fresh plain-JSON parse of that text for every caller (nobody can alter what the next caller
    receives) and a copy of the kernel's summary."""
    import hashlib

    raw = text.encode("utf-8") if isinstance(text, str) else text
    key = hashlib.sha256(raw).hexdigest()
    hit = _CHECKED.get(key)
    if hit is None:
        verdict = dict(check_text(raw, where))
        if len(_CHECKED) >= _CHECKED_MAX:
            _CHECKED.clear()
        hit = _CHECKED[key] = (raw, verdict)
    return json.loads(hit[0].decode("utf-8")), dict(hit[1])


def load_checked(path: str | Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """Read a certificate file and run the trusted kernel on exactly those bytes.

    Returns ``(data, verdict)``: the certificate as plain JSON (numbers as Python floats/ints and
    strings, as written) and the kernel's summary (``verdict["status"]`` is ``"verified"``,
    ``"refuted"`` or ``"inconclusive"``; only ``"verified"`` with ``verdict["checked"]`` is a proof).
    Anything that *uses* a certificate (controllers, reports, audits) reads it through this function
    and never trusts the ``status`` string of an unchecked file. The verdict is memoised per
    content hash within the process (:func:`checked_text`).

    Raises
    ------
    InputError
        The file cannot be read as a certificate (missing, a directory, malformed JSON, duplicate keys,
        wrong shapes): exit 2.
    CertificateRejected
        The kernel rejects it (a link fails): exit 1; the message names the file and the link.
    """
    from verify.errors import InputError

    p = Path(path)
    try:
        raw = p.read_bytes()
    except IsADirectoryError:
        raise InputError(f"{p}: is a directory, not a certificate file") from None
    except OSError as exc:
        raise InputError(f"{p}: cannot read the certificate ({exc.strerror or exc})") from None
    return checked_text(raw, str(p))
