"""The object-level Python API: certify a model, a network and a gain, and read certificates
through the trusted kernel.

::

    import verify

    model = verify.load_model("quad1d")              # or verify.FlatModel.define(...)
    net = verify.load_network("models/quad1d/network.json")
    gain = verify.load_gain(model, "paper_clf")      # or verify.Gain.from_matrices(K, P, kappa)
    cert = verify.certify(model, net, gain)          # -> Certificate; the kernel's verdict
    cert.save("quad1d.json")
    again = verify.Certificate.load("quad1d.json")   # the kernel runs first
    result = verify.check("quad1d.json")             # the kernel's result dict

:func:`certify` runs the same code as ``verify certify`` (:func:`verify.certify.pipeline.certify_objects`,
:func:`verify.certify.direct.certify_direct_objects`): the certificate of a model, network and
gain is byte for byte the one the command writes. A :class:`Certificate`'s ``status`` is always
the trusted kernel's verdict, never a status string read from a file without the kernel.
"""

from __future__ import annotations

import copy
import json
import math
import logging
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from decimal import Decimal
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from verify.numeric.defaults import EPSILON_TARGET_RATIO
from verify.errors import CertificateRejected, InputError, Verdict

if TYPE_CHECKING:  # pragma: no cover
    from verify.certify.outcome import CertifyOutcome
    from verify.gains import Gain
    from verify.model import FlatModel
    from verify.network import ReluNetwork

logger = logging.getLogger(__name__)

__all__ = ["Certificate", "certify", "check", "load_gain"]

#: The routes of :func:`certify`.
METHODS = ("network", "direct")


def _exact(value: Any, where: str) -> Fraction:
    """An exact number of a certificate as what it spells (:func:`verify.gains.numbers.exact_value`;
    imported on use, so that importing this module loads no numeric library)."""
    from verify.gains.numbers import exact_value

    return exact_value(value, where)


@dataclass(frozen=True)
class Certificate:
    """A certificate (contracts section 3) with the trusted kernel's verdict on it.

    Build one with :func:`certify` or :meth:`load`; constructing it directly is not a check.

    Attributes
    ----------
    status : Verdict
        The trusted kernel's verdict: VERIFIED only if the kernel accepted this exact certificate.
    lines : tuple of str
        The run's account, one line per stage (empty for a loaded file).
    timings : Mapping[str, float]
        Seconds per stage (for a loaded file: ``kernel_check``).
    kernel : Mapping or None
        The kernel's result dict for a loaded or checked file (:func:`check`), else None (the
        kernel ran inside :func:`certify`).
    """

    _data: dict[str, Any] = field(repr=False)
    status: Verdict
    lines: tuple[str, ...] = ()
    timings: Mapping[str, float] = field(default_factory=dict)
    kernel: Mapping[str, Any] | None = field(default=None, repr=False)
    _exact_data: dict[str, Any] | None = field(default=None, repr=False, compare=False)

    # -- construction --------------------------------------------------------------------------
    @classmethod
    def from_outcome(cls, outcome: CertifyOutcome) -> Certificate:
        """The certificate of a certify run (:class:`verify.certify.CertifyOutcome`).

        Parameters
        ----------
        outcome : CertifyOutcome
            What :func:`verify.certify.certify_objects` (or the name-based functions) returned; its
            status is the kernel's verdict.

        Returns
        -------
        Certificate
        """
        return cls(copy.deepcopy(outcome.certificate), outcome.status, tuple(outcome.lines), dict(outcome.timings))

    @classmethod
    def load(cls, path: str | Path, *, jobs: int = 1) -> Certificate:
        """Read a certificate file; the trusted kernel checks it first.

        Parameters
        ----------
        path : str or Path
            The certificate file.
        jobs : int
            Processes for the kernel's leaf checks (same verdict for any number).

        Returns
        -------
        Certificate
            ``status`` is the kernel's verdict (``"inconclusive"`` certificates claim nothing).

        Raises
        ------
        InputError
            The file cannot be read as a certificate (missing, malformed JSON, unknown fields...).
        CertificateRejected
            A link fails (``.link`` names it): the file claims something that does not hold.
        """
        import time

        t = time.perf_counter()
        raw = _read_certificate(path)  # read once: the kernel's verdict is on exactly these bytes
        result = _kernel(raw, str(path), jobs)
        seconds = time.perf_counter() - t
        data = json.loads(raw)
        exact = json.loads(raw, parse_float=Decimal)
        return cls(data, Verdict(result["status"]), (), {"kernel_check": seconds}, dict(result), exact)

    # -- what it claims ------------------------------------------------------------------------
    @property
    def verified(self) -> bool:
        """Whether the kernel verified the certificate (``status`` is VERIFIED)."""
        return self.status == Verdict.VERIFIED

    @property
    def model(self) -> str | None:
        """The model's name (None for an abstract problem)."""
        name = self._data.get("model")
        return name if isinstance(name, str) else None

    @property
    def level(self) -> Fraction:
        """The level c that the certificate claims (exact): E(P, c) lies in the tightened set."""
        src = self._exact_data if self._exact_data is not None else self._data
        return _exact(src.get("level"), "certificate: level")

    @property
    def epsilon(self) -> Fraction | tuple[Fraction, ...]:
        """The certified error bound (exact, network output units): one Fraction for a single
        input, a tuple (one per input) for a format-3 certificate; 0 for the direct route."""
        src = self._exact_data if self._exact_data is not None else self._data
        if "constraints" in src:
            return tuple(_exact(c.get("epsilon"), f"certificate: constraints[{j}].epsilon")
                         for j, c in enumerate(src["constraints"]))
        return _exact(src.get("epsilon"), "certificate: epsilon")

    @property
    def reason(self) -> str | None:
        """Why the certificate is not verified (its ``reason``), or None."""
        r = self._data.get("reason")
        return r if isinstance(r, str) else None

    def to_dict(self) -> dict[str, Any]:
        """The certificate JSON object (a deep copy: changing it changes nothing here).

        Returns
        -------
        dict
        """
        return copy.deepcopy(self._data)

    def save(self, path: str | Path) -> None:
        """Write the certificate as ``verify certify --out`` does (sorted keys, atomically: no
        half-written file).

        Parameters
        ----------
        path : str or Path
            The file to write.

        Raises
        ------
        InputError
            The path is a directory, not a regular file, or not writable.
        """
        from verify.certify.certificate import write_certificate
        from verify.files.outpaths import check_output_file

        write_certificate(self._data, check_output_file(path, option="path"))

    def __repr__(self) -> str:
        return f"Certificate(model={self.model!r}, status={self.status.value!r}, level={self._data.get('level')!r})"


def check(certificate: str | Path | Mapping[str, Any], *, jobs: int = 1) -> dict[str, Any]:
    """Run the trusted kernel on a certificate file or object (``verify check``).

    Parameters
    ----------
    certificate : str, Path or Mapping
        A certificate file, or the certificate object (e.g. :meth:`Certificate.to_dict`); an object
        is checked as the JSON it writes (floats as their ``repr``).
    jobs : int
        Processes for the leaf checks of large trees (the verdict does not depend on it).

    Returns
    -------
    dict
        The kernel's result: ``status`` (``"verified"``, ``"refuted"`` or ``"inconclusive"``),
        ``checked``, the trees' leaf counts, ``seconds``...

    Raises
    ------
    InputError
        Not a certificate (unreadable, malformed, unknown fields, beyond the limits): the kernel's
        link ``structure``.
    CertificateRejected
        Any other link fails; ``.link`` names it (``"level"``, ``"epsilon"``, ``"witnesses"``...).
    """
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise InputError(f"jobs: expected a positive integer, found {jobs!r}")
    if isinstance(certificate, Mapping):
        where = "certificate"
        try:
            text = json.dumps(certificate, sort_keys=True, allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise InputError(f"certificate: not a JSON object of the certificate format ({exc})") from None
    elif isinstance(certificate, (str, Path)):
        where = str(certificate)
        text = None
    else:
        raise InputError(f"certificate: expected a file path or a certificate object, found {type(certificate).__name__}")
    return _kernel(_read_certificate(where) if text is None else text, where, jobs)


def _read_certificate(path: str | Path) -> bytes:
    """A certificate file's bytes, read by the kernel's own reader (:func:`verify.check.read_file`);
    its ``structure`` failure reported as :class:`InputError`."""
    from verify.check import CheckFailure, read_file

    try:
        return read_file(str(path))
    except CheckFailure as exc:
        raise InputError(str(exc).split(": ", 1)[1]) from None


def _kernel(text: str | bytes, where: str, jobs: int) -> dict[str, Any]:
    """The trusted kernel on a certificate's exact JSON text; its failures as the toolkit's errors."""
    from verify.check import CheckFailure, check_certificate, load_exact

    try:
        return dict(check_certificate(load_exact(text, where), jobs=jobs))
    except CheckFailure as exc:
        if exc.link == "structure":
            msg = str(exc).split(": ", 1)[1]
            raise InputError(msg if msg.startswith(where) else f"{where}: {msg}") from None
        raise CertificateRejected(f"{where}: rejected by the kernel: {exc}", link=exc.link) from None


def load_gain(model: FlatModel, name: str | None = None) -> Gain:
    """A named gain of a model: a preset of its ``gains.toml`` (or of the ``gains`` given to
    :meth:`verify.FlatModel.define`), built and validated exactly (:func:`verify.gains.model_gain`).

    Parameters
    ----------
    model : FlatModel
        The model.
    name : str, optional
        The preset (None: the file's default).

    Returns
    -------
    Gain

    Raises
    ------
    InputError
        No gains, an unknown preset (the message lists the available ones), a malformed one.
    IllPosedError
        The preset fails exact validation.
    """
    from verify.gains import model_gain

    return model_gain(model, name)


def _as_model(model: Any) -> FlatModel:
    from verify.model import FlatModel, load_model

    if isinstance(model, FlatModel):
        return model
    if isinstance(model, (str, Path)):
        return load_model(model)
    raise InputError(f"model: expected a FlatModel (verify.load_model, verify.FlatModel.define) or a model name, "
                     f"found {type(model).__name__}")


def _as_gain(model: FlatModel, gain: Any) -> Gain:
    from verify.gains import Gain

    if isinstance(gain, Gain):
        return gain
    if gain is None or isinstance(gain, str):
        return load_gain(model, gain)
    raise InputError(f"gain: expected a Gain (verify.load_gain, verify.Gain.from_matrices), a preset name or None, "
                     f"found {type(gain).__name__}")


def _as_networks(model: FlatModel, network: Any) -> tuple[list[ReluNetwork], list[str] | None]:
    """The networks and, when read here from files, their sources."""
    from verify.network import ReluNetwork, load_network

    if network is None:
        if model.folder is None:
            raise InputError("network: required for a model defined in Python (verify.load_network, or a file path)")
        paths = list(model.network_paths)
        for p in paths:
            if not p.is_file():
                raise InputError(f"{p}: no network file; run `verify train {model.name}` first")
        return [load_network(p, inputs=model.network_inputs) for p in paths], [str(p) for p in paths]
    items = list(network) if isinstance(network, (list, tuple)) else [network]
    nets: list[ReluNetwork] = []
    sources: list[str] = []
    from_files = False
    for j, item in enumerate(items):
        if isinstance(item, ReluNetwork):
            nets.append(item)
            sources.append(f"networks[{j}]" if len(items) > 1 else "network")
        elif isinstance(item, (str, Path)):
            nets.append(load_network(item, inputs=model.network_inputs))
            sources.append(str(item))
            from_files = True
        else:
            raise InputError(f"network: expected a ReluNetwork or a file path (or a list, one per input), "
                             f"found {type(item).__name__}")
    return nets, (sources if from_files else None)


def certify(
    model: FlatModel | str,
    network: ReluNetwork | str | Path | Sequence[ReluNetwork | str | Path] | None = None,
    gain: Gain | str | None = None,
    *,
    method: Literal["network", "direct"] = "network",
    rel_tol: float | None = None,
    max_boxes: int | None = None,
    epsilon_rule: Literal["first", "second"] = "second",
    epsilon_target_ratio: float = EPSILON_TARGET_RATIO,
    time_limit: float | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Callable[[str, float], None] | None = None,
    on_line: Callable[[str], None] | None = None,
    allow_model_mismatch: bool = False,
) -> Certificate:
    """Certify an invariant ellipsoid of a model: the paper's route through a ReLU network
    (Procedure 1, the second pass and the trusted kernel), or the direct route on phi_u.

    Parameters
    ----------
    model : FlatModel or str
        The model (:func:`verify.load_model`, :meth:`verify.FlatModel.define`), or a shipped name
        or model folder.
    network : ReluNetwork, path, or a list of them, optional
        The network (a model with m inputs takes a list of m, in the order of its inputs); default:
        the model folder's configured file(s). Not with ``method="direct"``.
    gain : Gain or str, optional
        The gain (:func:`verify.load_gain`, :meth:`verify.Gain.from_matrices`,
        :func:`verify.lqr_gain`, :func:`verify.lmi_gain`), or a preset name; default: the model's
        default preset. Validated exactly before any work.
    method : {"network", "direct"}
        ``"network"`` (default): the paper's route. ``"direct"``: a box tree on phi_u itself, no
        network, no workspace (single-input models).
    rel_tol : float, optional
        The direct route's target gap between certified and refuted level (default 1e-3); only
        with ``method="direct"``.
    max_boxes : int, optional
        The direct route's box budget (default :data:`verify.direct.DIRECT_MAX_BOXES`); only with
        ``method="direct"``.
    epsilon_rule : {"first", "second"}
        Leaf rule of the error-bound tree (network route).
    epsilon_target_ratio : float
        Stop refining the error bound once certified/witness is at most this (network route; default
        :data:`verify.numeric.defaults.EPSILON_TARGET_RATIO`).
    time_limit : float, optional
        Seconds shared among the stages that take a limit (network route; None: none). A stage
        stopped by it makes the certificate inconclusive, never verified.
    workers : int, optional
        Run the tree-shaped stages on a local Dask cluster of this many processes (``--workers``).
    scheduler : str, optional
        Or on a running Dask scheduler at this address (``--scheduler``).
    progress : callable(str, float) -> None, optional
        Called with a stage name and the fraction done (network route).
    on_line : callable(str) -> None, optional
        Called with each stage line as it finishes (the certificate's ``lines`` hold them all).
    allow_model_mismatch : bool
        Use a network whose metadata says it was trained for another model (a warning and a line);
        default False: refused.

    Returns
    -------
    Certificate
        Its ``status`` is the trusted kernel's verdict. A failed proof is not an exception: the
        status is REFUTED or INCONCLUSIVE and ``reason`` says why.

    Raises
    ------
    InputError, DimensionError, IllPosedError, DomainError
        Bad input (one line naming the argument or file and the field): an unknown method,
        networks of other inputs, a network trained for another model, a gain that fails the decay
        condition, epsilon >= u_bar/u_scale, options of the other route.
    """
    from verify.certify.direct import certify_direct_objects
    from verify.certify.outcome import MISMATCH_HINT_PYTHON
    from verify.certify.pipeline import certify_objects
    from verify.parallel import open_engine

    if method not in METHODS:
        raise InputError(f"method: expected one of {', '.join(repr(m) for m in METHODS)}, found {method!r}")
    if not isinstance(allow_model_mismatch, bool):
        raise InputError(f"allow_model_mismatch: expected True or False, found {allow_model_mismatch!r}")
    for key, val in (("epsilon_target_ratio", epsilon_target_ratio), ("time_limit", time_limit)):
        if val is not None and (isinstance(val, bool) or not isinstance(val, (int, float)) or not val > 0):
            raise InputError(f"{key}: expected a positive number, found {val!r}")
    if (isinstance(epsilon_target_ratio, bool) or not isinstance(epsilon_target_ratio, (int, float))
            or not (math.isfinite(epsilon_target_ratio) and epsilon_target_ratio > 1)):
        # the set certify_epsilon accepts, checked before any work and under the caller's keyword
        raise InputError(f"epsilon_target_ratio: expected a finite number > 1, found {epsilon_target_ratio!r}")
    if epsilon_rule not in ("first", "second"):
        raise InputError(f"epsilon_rule: expected 'first' or 'second', found {epsilon_rule!r}")
    for key, fn in (("progress", progress), ("on_line", on_line)):
        if fn is not None and not callable(fn):
            raise InputError(f"{key}: expected a callable or None, found {type(fn).__name__}")
    m = _as_model(model)
    g = _as_gain(m, gain)
    if method == "direct":
        if network is not None:
            raise InputError("network: the direct route certifies phi_u itself and takes no network")
        with open_engine(workers, scheduler) as engine:
            outcome = certify_direct_objects(m, g, rel_tol=1e-3 if rel_tol is None else rel_tol, max_boxes=max_boxes,
                                             engine=engine,
                                             on_line=on_line, progress=progress)
        return Certificate.from_outcome(outcome)
    if rel_tol is not None:
        raise InputError("rel_tol: applies to method='direct' only")
    if max_boxes is not None:
        raise InputError("max_boxes: applies to method='direct' only")
    nets, sources = _as_networks(m, network)
    with open_engine(workers, scheduler) as engine:
        outcome = certify_objects(m, nets, g, epsilon_target_ratio=float(epsilon_target_ratio), epsilon_rule=epsilon_rule,
                                  time_limit=time_limit, progress=progress, engine=engine, on_line=on_line,
                                  allow_model_mismatch=allow_model_mismatch, network_sources=sources,
                                  mismatch_hint=MISMATCH_HINT_PYTHON)
    return Certificate.from_outcome(outcome)
