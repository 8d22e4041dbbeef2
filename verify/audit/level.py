"""The certified level for a gain preset (the whole ``verify certify`` pipeline, kernel included)
and its tightness: level / exact-constraint limit, the limit estimated from above by ray casting on
phi_u (:func:`verify.direct.ray_cast_limit`), so the ratio is a lower estimate of the true
tightness."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING, Any

from verify.errors import InputError

if TYPE_CHECKING:  # pragma: no cover
    from verify.direct import RayCastResult
    from verify.gains import Gain
    from verify.model import FlatModel

__all__ = ["LevelOutcome", "level_for_gain"]


@dataclass(frozen=True)
class LevelOutcome:
    """The certified level for a gain and its tightness.

    Attributes
    ----------
    gain
        Gain preset name.
    status
        The certificate's status (``verified``/``refuted``/``inconclusive``).
    level
        The certified level (None unless ``verified``); ``level_exact`` its decimal string.
    level_upper
        The certificate's upper bound with its witness point.
    active_piece
        Which piece attains the level (network bound or workspace face).
    exact_limit
        Ray-cast upper estimate of the largest level admissible for the exact constraint
        ``|phi_u(z, Kz)| <= u_bar`` (None if it could not be computed).
    tightness_ratio
        ``level / exact_limit``.
    certificate
        The full certificate (not serialised by :meth:`to_dict`).
    """

    gain: str
    status: str
    level: float | None
    level_exact: str | None
    level_upper: Mapping[str, Any] | None
    active_piece: Mapping[str, Any] | None
    exact_limit: float | None
    tightness_ratio: float | None
    reason: str | None
    certificate: Mapping[str, Any] = field(repr=False, default_factory=dict)
    seconds: float = 0.0
    ray: RayCastResult | None = field(repr=False, compare=False, default=None)

    def to_dict(self) -> dict[str, Any]:
        """The level and its tightness (without the certificate) as a JSON-serialisable dict of plain
        lists, numbers and strings (the ``--json`` form)."""
        return {
            "gain": self.gain,
            "status": self.status,
            "level": self.level,
            "level_exact": self.level_exact,
            "level_upper": None if self.level_upper is None else dict(self.level_upper),
            "active_piece": None if self.active_piece is None else dict(self.active_piece),
            "exact_limit_ray_cast": self.exact_limit,
            "tightness_ratio": self.tightness_ratio,
            "reason": self.reason,
            "seconds": self.seconds,
        }


def level_for_gain(model_arg: str | Path, config: str | None, gain_name: str, network_path: Path,
                    model: FlatModel, progress: Callable[[str, float], None] | None = None,
                    allow_model_mismatch: bool = False) -> tuple[LevelOutcome, Gain]:
    """The certified level of ``verify certify`` for a gain preset, and its tightness ratio.

    Parameters
    ----------
    model_arg
        The model as given on the command line (shipped name or folder).
    config
        The model's configuration.
    gain_name
        The gain preset.
    network_path
        The audited network file.
    model
        The loaded model (its folder holds ``gains.toml``).
    progress
        Called as ``progress(stage, fraction)``: ``"level: STAGE"`` for each stage of
        :func:`verify.certify.pipeline.certify_model`, then ``"level: ray cast"`` (0, then 1). It
        changes nothing computed.
    allow_model_mismatch
        Passed to :func:`~verify.certify.pipeline.certify_model` (a network trained for another model).

    Returns
    -------
    tuple of (LevelOutcome, Gain)
        The outcome and the validated gain.

    Raises
    ------
    InputError
        If the model has no folder with ``gains.toml``, or the preset is malformed.
    """
    from verify.direct import ray_cast_limit
    from verify.errors import VerifyError
    from verify.gains import load_gain
    from verify.certify.pipeline import certify_model

    t0 = time.perf_counter()
    gain = load_gain(model.folder, gain_name, model.A, model.B) if model.folder is not None else None
    if gain is None:
        raise InputError(f"--gain: the model {model.name} has no folder with gains.toml")
    outcome = certify_model(str(model_arg), config=config, gain_name=gain_name, network_path=str(network_path),
                            progress=None if progress is None else (lambda stage, f: progress(f"level: {stage}", f)),
                            allow_model_mismatch=allow_model_mismatch)
    cert = outcome.certificate
    status = outcome.status.value
    level = float(Fraction(cert["level"])) if status == "verified" else None
    limit = ratio = ray = None
    reason = cert.get("reason")
    if progress is not None:
        progress("level: ray cast", 0.0)
    try:
        ray = ray_cast_limit(model, gain)
        limit = ray.limit
        if level is not None and limit > 0:
            ratio = level / limit
    except VerifyError as exc:
        reason = (reason + "; " if reason else "") + f"ray cast: {str(exc).splitlines()[0]}"
    if progress is not None:
        progress("level: ray cast", 1.0)
    summary = cert.get("summary") or {}
    return LevelOutcome(gain=gain.name, status=status, level=level, level_exact=str(cert["level"]) if level is not None else None,
                        level_upper=cert.get("level_upper"), active_piece=summary.get("active_piece"),
                        exact_limit=limit, tightness_ratio=ratio, reason=reason, certificate=cert,
                        seconds=time.perf_counter() - t0, ray=ray), gain
