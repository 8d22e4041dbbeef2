"""What a report is about: a certificate (or an audit) read into plain objects, and its box tree.

:func:`subject_from_certificate` reads the certificate of contracts section 3 into a
:class:`Subject`: the model rebuilt from ``system`` (so the report needs no model folder), the
network, the gain, the workspace and the claimed numbers, with its box trees decoded by
:func:`verify.certify.boxtree.decode_box_tree` (for drawing and statistics; the kernel re-checks
the trees exactly).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from verify.certify.boxtree import BoxTree, decode_box_tree
from verify.errors import InputError
from verify.numeric.arrays import readonly
from verify.numeric.exact import exact_number

if TYPE_CHECKING:  # pragma: no cover
    from verify.gains import Gain
    from verify.model import FlatModel
    from verify.network import ReluNetwork


def _number(x: Any, where: str) -> Fraction:
    """A certificate number (JSON number, decimal string or ``"p/q"``) as an exact Fraction."""
    return exact_number(x, where, floats=True)


def _numbers(x: Any, where: str, n: int | None = None) -> list[Fraction]:
    if not isinstance(x, list) or (n is not None and len(x) != n):
        raise InputError(f"{where}: expected a list of {n if n is not None else 'some'} numbers")
    return [_number(v, f"{where}[{i}]") for i, v in enumerate(x)]


@dataclass(frozen=True)
class Subject:
    """Everything a report shows, read from a certificate (or assembled by an audit).

    ``status`` is the trusted kernel's verdict (set by :func:`~verify.report.render.write_report`,
    which runs or receives it before anything else; None until then), never the file's string.
    ``gain``, ``level`` and the certificate-only fields are None for an audit without a gain;
    ``model`` is None for an abstract problem (no ``system``). A ``"method": "direct"`` certificate
    has no network and no workspace (``network`` None, ``lower``/``upper`` empty, epsilon 0): its
    proof tree (``direct_tree``) covers the root box ``direct_root`` around E(P, level).
    """

    source: str
    cert: Mapping[str, Any]
    network: ReluNetwork | None
    model: FlatModel | None
    gain: Gain | None
    lower: np.ndarray
    upper: np.ndarray
    u_bar: float
    u_scale: float
    epsilon: float | None
    epsilon_exact: str | None
    epsilon_lower: Mapping[str, Any] | None
    level: float | None
    level_exact: str | None
    level_upper: Mapping[str, Any] | None
    status: str | None
    tree: BoxTree | None = None
    certificate_path: str | None = None
    notes: tuple[str, ...] = field(default_factory=tuple)
    method: str = "network"
    direct_tree: BoxTree | None = None
    direct_root: tuple[np.ndarray, np.ndarray] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "lower", readonly(self.lower))
        object.__setattr__(self, "upper", readonly(self.upper))

    @property
    def n(self) -> int | None:
        if self.gain is not None:
            return self.gain.n
        return self.model.n if self.model is not None else None

    @property
    def direct(self) -> bool:
        """A direct-method certificate (no network)."""
        return self.method == "direct"

    @property
    def bound(self) -> float | None:
        """The tightened bound ``u_bar/u_scale - epsilon`` (network output units)."""
        return None if self.epsilon is None else self.u_bar / self.u_scale - self.epsilon

    @property
    def model_name(self) -> str:
        m = self.cert.get("model")
        return str(m) if m is not None else (self.model.name if self.model is not None else "(abstract problem)")

    @property
    def config(self) -> str | None:
        s = system_definition(self.cert)
        if s is not None and s.get("config"):
            return str(s["config"])
        return self.model.config if self.model is not None else None

    @property
    def summary(self) -> Mapping[str, Any]:
        s = self.cert.get("summary")
        return s if isinstance(s, Mapping) else {}


def read_certificate(path: str | Path) -> dict[str, Any]:
    """Read a certificate file as plain JSON (numbers as floats/ints; strings kept), **unchecked**:
    for inspecting a file only. Anything that uses a certificate reads it with
    :func:`verify.certify.certificate.load_checked` (the kernel first), as :func:`~verify.report.render.report_certificate` does."""
    from verify.files.jsonio import read_json

    p = Path(path)
    data = read_json(p, what="certificate file")
    if not isinstance(data, dict):
        raise InputError(f"{p}: expected a JSON object (a certificate)")
    return data


def system_definition(cert: Mapping[str, Any]) -> dict[str, Any] | None:
    """The model definition of a certificate: ``system`` plus, in format 2, the descriptive keys
    (description, config, network file, phi_u_expanded) kept in ``summary.system``."""
    s = cert.get("system")
    if not isinstance(s, Mapping):
        return None
    summary = cert.get("summary")
    info = summary.get("system") if isinstance(summary, Mapping) else None
    return {**(info if isinstance(info, Mapping) else {}), **s}


def subject_from_certificate(cert: Mapping[str, Any], *, source: str = "certificate",
                             path: str | None = None) -> Subject:
    """Read a certificate into a :class:`Subject` (raises :class:`InputError` naming the field)."""
    from verify.gains import Gain
    from verify.model import FlatModel
    from verify.network import ReluNetwork

    direct = cert.get("method") == "direct"
    required = ("u_bar", "epsilon", "K", "P", "kappa", "level") + (("system",) if direct else ("network", "workspace"))
    for key in required:
        if key not in cert:
            raise InputError(f"{source}: missing key '{key}'")
    net = None
    lo: list[Fraction] = []
    hi: list[Fraction] = []
    if not direct:
        net = ReluNetwork.from_dict(cert["network"], source=f"{source}.network")
        ws = cert["workspace"]
        if not isinstance(ws, Mapping) or "lower" not in ws or "upper" not in ws:
            raise InputError(f"{source}.workspace: expected an object with 'lower' and 'upper'")
        d = net.n_inputs
        lo = _numbers(ws["lower"], f"{source}.workspace.lower", d)
        hi = _numbers(ws["upper"], f"{source}.workspace.upper", d)
    K = _numbers(cert["K"], f"{source}.K")
    n = len(K)
    P = cert["P"]
    if not isinstance(P, list) or len(P) != n:
        raise InputError(f"{source}.P: expected {n} rows of {n} numbers (n = len(K))")
    P_exact = [_numbers(row, f"{source}.P[{i}]", n) for i, row in enumerate(P)]
    kappa = _number(cert["kappa"], f"{source}.kappa")
    gname = "certificate"
    gkind = "preset"
    summary = cert.get("summary")
    gobj = summary.get("gain") if isinstance(summary, Mapping) else None  # format 2: informational fields
    if not isinstance(gobj, Mapping):                                       # live in summary
        gobj = cert.get("gain")                                             # format 1
    notes: tuple[str, ...] = ()
    objective = ""
    if isinstance(gobj, Mapping):
        gname = str(gobj.get("name", gname))
        notes = tuple(str(s) for s in gobj.get("notes", ()) or ())
        objective = str(gobj.get("objective", ""))
        gkind = str(gobj.get("kind", gkind))
    from verify.gains import GAIN_KINDS

    gain = Gain(name=gname, kind=gkind if gkind in GAIN_KINDS else "preset", K_exact=tuple(K),
                P_exact=tuple(tuple(r) for r in P_exact),
                kappa_exact=kappa, objective=objective, notes=notes)
    model = None
    system = system_definition(cert)
    if system is not None:
        model = FlatModel.from_dict(system, source=f"{source}.system", check=False)
        if net is not None and tuple(model.network_inputs) != net.inputs:
            raise InputError(f"{source}.network.inputs: expected {list(model.network_inputs)} (system.network_inputs), "
                             f"found {list(net.inputs)}")
    eps_q = _number(cert["epsilon"], f"{source}.epsilon")
    lev_q = _number(cert["level"], f"{source}.level")
    u_bar = _number(cert["u_bar"], f"{source}.u_bar")
    u_scale = _number(cert.get("u_scale", 1), f"{source}.u_scale")
    if u_bar <= 0 or u_scale <= 0:
        raise InputError(f"{source}.u_bar: u_bar and u_scale must be positive")
    tree = dtree = droot = None
    proof = cert.get("proof")
    if isinstance(proof, Mapping) and proof.get("epsilon_tree") is not None and not direct:
        tree = decode_box_tree(proof["epsilon_tree"], [float(x) for x in lo], [float(x) for x in hi])
    if direct and isinstance(proof, Mapping) and isinstance(proof.get("direct_root"), Mapping):
        root = proof["direct_root"]
        rlo = np.array([float(x) for x in _numbers(root.get("lower"), f"{source}.proof.direct_root.lower", n)])
        rhi = np.array([float(x) for x in _numbers(root.get("upper"), f"{source}.proof.direct_root.upper", n)])
        droot = (rlo, rhi)
        if proof.get("direct_tree") is not None:
            dtree = decode_box_tree(proof["direct_tree"], rlo, rhi, where="proof.direct_tree")
    el = cert.get("epsilon_lower")
    lu = cert.get("level_upper")
    return Subject(
        source=source, cert=cert, network=net, model=model, gain=gain,
        lower=np.array([float(x) for x in lo]), upper=np.array([float(x) for x in hi]),
        u_bar=float(u_bar), u_scale=float(u_scale),
        epsilon=float(eps_q), epsilon_exact=str(cert["epsilon"]),
        epsilon_lower=el if isinstance(el, Mapping) else None,
        level=float(lev_q), level_exact=str(cert["level"]),
        level_upper=lu if isinstance(lu, Mapping) else None,
        status=None,  # the kernel's verdict, filled in by write_report (never the file's string)
        tree=tree, certificate_path=path, method="direct" if direct else "network", direct_tree=dtree,
        direct_root=droot,
    )


def subject_from_audit(result: Any) -> Subject:
    """A :class:`Subject` for an audit without a certificate (no gain, no level): the model, the
    network, the certified epsilon and its box tree (``result`` is a :class:`verify.audit.AuditResult`)."""
    from verify.certify.certificate import exact_str

    model, net, eps = result.model_obj, result.network_obj, result.epsilon
    lo_e, hi_e = model.workspace_exact
    cert = {
        "model": model.name,
        "system": model.to_dict(),
        "workspace": {"lower": [exact_str(v) for v in lo_e], "upper": [exact_str(v) for v in hi_e]},
        "u_bar": exact_str(model.u_bar_exact),
        "u_scale": exact_str(model.u_scale_exact),
        "epsilon": eps.epsilon,
        "summary": {"epsilon_certificate": {k: v for k, v in eps.to_dict().items() if k not in ("tree", "seconds")}},
    }
    lo, hi = model.workspace
    return Subject(
        source=str(result.network_path), cert=cert, network=net, model=model, gain=None,
        lower=np.asarray(lo, dtype=float), upper=np.asarray(hi, dtype=float), u_bar=model.u_bar,
        u_scale=model.u_scale, epsilon=float(Fraction(eps.epsilon)), epsilon_exact=eps.epsilon,
        epsilon_lower=eps.epsilon_lower(), level=None, level_exact=None, level_upper=None, status=None,
        tree=decode_box_tree(list(eps.tree), lo, hi),
    )
