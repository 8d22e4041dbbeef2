r"""What every controller shares: certificate data, the compiled model maps, the controller protocol.

Certificates are *read*, never recomputed: :func:`read_certificate` takes ``P``, ``K``, ``kappa`` and
``level`` as the exact decimals (or ``"p/q"`` ratios) they spell, with :class:`fractions.Fraction`,
and derives the doubles used online (the level rounded *down* to a double, so that a set tested
against the float level is inside the certified one). A controller that needs a certified set
refuses a certificate whose ``status`` is not ``"verified"``: it is then *not applicable*
(:class:`NotApplicableError`, exit 3 on the command line).

:class:`FastModel` holds the model maps compiled to scalar Python (:mod:`._compile`): the
controllers' hot paths use them, never the numpy tree evaluator.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from ..errors import DimensionError, DomainError, InputError, VerifyError
from ..model import FlatModel
from ..model.spec import FLAT_INPUT
from ._compile import CodeWriter, compile_function

__all__ = [
    "PROOFS_DIR",
    "CertificateData",
    "Controller",
    "FastModel",
    "NotApplicableError",
    "default_certificate_path",
    "read_certificate",
]

#: Folder of the shipped certificates (``<repo>/proofs``).
PROOFS_DIR = Path(__file__).resolve().parent.parent.parent / "proofs"


class NotApplicableError(VerifyError, ValueError):
    """The controller cannot be used from this state or with this certificate (exit 3).

    ``reason`` is a one-line explanation (e.g. ``V_x(x0) = 21.5 > level 1.68``).
    """

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


# ------------------------------------------------------------------------------------------------
# certificates
# ------------------------------------------------------------------------------------------------
def _exact(x: Any, name: str) -> Fraction:
    if isinstance(x, bool) or x is None:
        raise InputError(f"{name}: expected a number, found {x!r}")
    if isinstance(x, int):
        return Fraction(x)
    if isinstance(x, float):
        if not math.isfinite(x):
            raise InputError(f"{name}: expected a finite number, found {x!r}")
        return Fraction(repr(x))  # a JSON number denotes the decimal it spells
    if isinstance(x, str):
        try:
            return Fraction(x.strip())
        except (ValueError, ZeroDivisionError):
            raise InputError(f"{name}: expected a decimal or 'p/q' string, found {x!r}") from None
    raise InputError(f"{name}: expected a number, found {type(x).__name__}")


def _float_down(q: Fraction) -> float:
    """The largest double <= q."""
    f = float(q)
    if Fraction(f) > q:
        f = math.nextafter(f, -math.inf)
    return f


def _ro(a: Any) -> np.ndarray:
    out = np.array(a, dtype=float)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class CertificateData:
    """The parts of a certificate (contracts section 3) that the controllers use.

    Attributes
    ----------
    path
        Where it was read from (None if built from a dictionary).
    model
        The certificate's ``model`` (a name or None).
    status
        ``"verified"``, ``"refuted"`` or ``"inconclusive"``.
    gain_name
        ``gain.name`` if recorded (e.g. ``"paper_clf"``, ``"fmpc"``).
    P_exact, K_exact, kappa_exact, level_exact
        The exact numbers of the certificate.
    P, K, kappa
        Their nearest doubles (read-only arrays).
    level
        The largest double <= ``level_exact``.
    """

    path: Path | None
    model: str | None
    status: str
    gain_name: str | None
    P_exact: tuple[tuple[Fraction, ...], ...]
    K_exact: tuple[Fraction, ...]
    kappa_exact: Fraction
    level_exact: Fraction
    P: np.ndarray = field(init=False, repr=False)
    K: np.ndarray = field(init=False, repr=False)
    kappa: float = field(init=False)
    level: float = field(init=False)

    def __post_init__(self) -> None:
        n = len(self.K_exact)
        if len(self.P_exact) != n or any(len(r) != n for r in self.P_exact):
            raise DimensionError(f"{self.where}: P: expected shape {n}x{n} (K has {n} entries)")
        set_ = object.__setattr__
        set_(self, "P", _ro([[float(v) for v in r] for r in self.P_exact]))
        set_(self, "K", _ro([float(v) for v in self.K_exact]))
        set_(self, "kappa", float(self.kappa_exact))
        set_(self, "level", _float_down(self.level_exact))

    @property
    def where(self) -> str:
        return str(self.path) if self.path is not None else "certificate"

    @property
    def n(self) -> int:
        return len(self.K_exact)

    @property
    def verified(self) -> bool:
        return self.status == "verified"

    def require_verified(self, what: str) -> None:
        """Raise :class:`NotApplicableError` unless the certificate is verified."""
        if not self.verified:
            raise NotApplicableError(
                f"{what} needs a verified certificate; {self.where} has status {self.status!r}, so its "
                f"level {self.level_exact} is not a proven invariant level"
            )

    def summary(self) -> dict[str, Any]:
        return {
            "path": str(self.path) if self.path else None,
            "model": self.model,
            "status": self.status,
            "gain": self.gain_name,
            "level": str(self.level_exact),
            "kappa": str(self.kappa_exact),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], *, path: Path | None = None) -> CertificateData:
        where = str(path) if path else "certificate"
        if not isinstance(d, Mapping):
            raise InputError(f"{where}: expected a JSON object")
        for key in ("P", "K", "kappa", "level", "status"):
            if key not in d:
                raise InputError(f"{where}: missing key {key!r}")
        P, K = d["P"], d["K"]
        if not isinstance(K, list) or not K:
            raise DimensionError(f"{where}: K: expected a non-empty list of numbers")
        if not isinstance(P, list) or not all(isinstance(r, list) for r in P):
            raise DimensionError(f"{where}: P: expected a list of rows")
        status = d["status"]
        if status not in ("verified", "refuted", "inconclusive"):
            raise InputError(f"{where}: status: expected verified/refuted/inconclusive, found {status!r}")
        gain = d.get("gain")
        gain_name = gain.get("name") if isinstance(gain, Mapping) else None
        return cls(
            path=path,
            model=d.get("model"),
            status=status,
            gain_name=gain_name,
            P_exact=tuple(tuple(_exact(v, f"{where}: P[{i}][{j}]") for j, v in enumerate(r)) for i, r in enumerate(P)),
            K_exact=tuple(_exact(v, f"{where}: K[{i}]") for i, v in enumerate(K)),
            kappa_exact=_exact(d["kappa"], f"{where}: kappa"),
            level_exact=_exact(d["level"], f"{where}: level"),
        )


def read_certificate(path: str | Path) -> CertificateData:
    """Read a certificate file with :mod:`json` and exact :class:`~fractions.Fraction` numbers."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise InputError(f"{p}: cannot read the certificate ({exc.strerror})") from None
    try:
        d = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{p}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
    return CertificateData.from_dict(d, path=p)


def default_certificate_path(model_name: str, controller: str) -> Path:
    """``proofs/<model>.json`` (CLF, ERG) or ``proofs/<model>_fmpc.json`` (FMPC)."""
    suffix = "_fmpc" if controller == "fmpc" else ""
    return PROOFS_DIR / f"{model_name}{suffix}.json"


# ------------------------------------------------------------------------------------------------
# compiled model maps
# ------------------------------------------------------------------------------------------------
class FastModel:
    """Scalar-Python versions of a :class:`~verify.model.FlatModel`'s maps.

    Every function takes and returns plain floats (states unpacked as positional arguments):
    ``phi_x_inv(*x) -> z``, ``phi_x(*z) -> x``, ``f(*x)``, ``g(*x)`` (tuples), ``phi_u(*z, v)``
    (a float), ``rhs(u, *x) -> list`` (x' = f + g u, for the plant integrator). Out-of-domain
    arguments raise :class:`~verify.errors.DomainError` through :meth:`guard`.

    Generated kernels use the argument names ``_x0.._x{n-1}`` (states) and ``_z0..`` (flat
    coordinates), never the model's own names, so that no model name can shadow a temporary.
    """

    def __init__(self, model: FlatModel) -> None:
        self.model = model
        self.n = n = model.n
        self.xargs = tuple(f"_x{i}" for i in range(n))
        self.zargs = tuple(f"_z{i}" for i in range(n))
        self.xenv = dict(zip(model.state_names, self.xargs))
        self.zenv = dict(zip(model.flat_names, self.zargs))
        self.phi_x_inv = self._vector("phi_x_inv", model.phi_x_inv_exprs, self.xargs, self.xenv)
        self.phi_x = self._vector("phi_x", model.phi_x_exprs, self.zargs, self.zenv)
        self.f = self._vector("f", model.f_exprs, self.xargs, self.xenv)
        self.g = self._vector("g", model.g_exprs, self.xargs, self.xenv)
        w = CodeWriter()
        env = dict(self.zenv)
        env[FLAT_INPUT] = "_v"
        w.emit(f"return {w.expr(model.phi_u_expr, env)}")
        self.phi_u: Callable[..., float] = compile_function("phi_u", self.zargs + ("_v",), w.lines)
        w = CodeWriter()
        parts = [f"{w.expr(fe, self.xenv)} + ({w.expr(ge, self.xenv)}) * _u"
                 for fe, ge in zip(model.f_exprs, model.g_exprs)]
        w.emit(f"return [{', '.join(parts)}]")
        self.rhs: Callable[..., list[float]] = compile_function("rhs", ("_u",) + self.xargs, w.lines)

    @staticmethod
    def _vector(name: str, exprs: Sequence[Any], args: Sequence[str], env: Mapping[str, str]) -> Callable[..., tuple[float, ...]]:
        w = CodeWriter()
        outs = [w.expr(e, env) for e in exprs]
        w.emit(f"return ({', '.join(outs)},)")
        return compile_function(name, args, w.lines)

    def guard(self, fn: Callable[..., Any], *args: float, what: str = "map") -> Any:
        """``fn(*args)`` with math domain errors turned into :class:`DomainError`."""
        try:
            return fn(*args)
        except (ValueError, ZeroDivisionError, OverflowError) as exc:
            raise DomainError(f"{self.model.source}: {what} undefined at {list(args)} ({exc})") from None

    def V(self, P: np.ndarray, x: Sequence[float]) -> float:
        """V_x(x) = phi_x_inv(x)' P phi_x_inv(x) (numpy; not for hot paths)."""
        z = np.array(self.guard(self.phi_x_inv, *x, what="phi_x_inv"))
        return float(z @ P @ z)


# ------------------------------------------------------------------------------------------------
# protocol
# ------------------------------------------------------------------------------------------------
class Controller(Protocol):
    """The interface :func:`verify.control.simulate.simulate` drives.

    ``reset(x0)`` checks applicability (raises :class:`NotApplicableError`) and clears the state;
    ``step(x)`` returns the input u to hold over the next sample period (the only call that is
    timed); ``diagnostics()`` describes the last step (called outside the timed region);
    ``settings()`` the tunings and solver options, for the record beside every timing.
    """

    name: str

    def reset(self, x0: Sequence[float]) -> None: ...

    def step(self, x: Sequence[float]) -> float: ...

    def diagnostics(self) -> dict[str, Any]: ...

    def settings(self) -> dict[str, Any]: ...


def quadratic_form_source(P: np.ndarray, d: Sequence[str]) -> str:
    """Python source of d' P d with P symmetric (upper triangle doubled), constants inlined."""
    n = len(d)
    terms = []
    for i in range(n):
        terms.append(f"{float(P[i, i])!r} * {d[i]} * {d[i]}")
        for j in range(i + 1, n):
            c = float(P[i, j] + P[j, i])
            if c != 0.0:
                terms.append(f"{c!r} * {d[i]} * {d[j]}")
    return " + ".join(terms)


def linear_form_source(c: Sequence[float] | np.ndarray, d: Sequence[str]) -> str:
    """Python source of sum c_i d_i (zero coefficients dropped)."""
    terms = [f"{float(ci)!r} * {di}" for ci, di in zip(c, d) if float(ci) != 0.0]
    return " + ".join(terms) if terms else "0.0"
