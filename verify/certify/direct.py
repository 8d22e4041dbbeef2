r"""``verify certify MODEL --method direct``: a certificate whose proof is a box tree on phi_u alone.

The claim is :math:`E(P, c) \subseteq \{z : |\phi_u(z, Kz)| \le \bar u\}` with phi_u defined on
:math:`E(P, c)`, for the model's exact phi_u and a validated gain: no network, no workspace, no
epsilon. It is the yardstick the network route is judged against (issue 4, section 5).

1. load the model and the gain (validated exactly);
2. :func:`verify.direct.direct_level`: ray casting for a refuted level, then a best-first branch and
   bound over boxes of z whose leaves are ``inside`` (phi_u enclosed within +-u_bar) or
   ``outside`` (the box misses the ellipsoid);
3. the certified level rounded down to 12 significant digits; each ``outside`` leaf gets the point
   :math:`z_0` of its tangent-plane bound :math:`z'Pz \ge 2 z_0'Pz - z_0'Pz_0` (the float minimiser
   of z'Pz over the box, written as the shortest decimal that round-trips, or exactly when that
   decimal's bound misses), checked here in exact rationals;
4. the certificate (``method: "direct"``, ``network``/``workspace`` null, ``epsilon`` "0",
   ``level_upper`` the refuted level and its counterexample) goes through the trusted kernel on the
   exact JSON that would be written: the status is ``"verified"`` only if the kernel accepts it.

Certificate layout (read by :class:`verify.check.kernel.DirectCertificate`)::

    proof.direct_root = {"lower": [...], "upper": [...]}      # contains E(P, level)
    proof.direct_tree = [split dim | {"kind": "inside"} | {"kind": "outside", "z0": [...]}, ...]
                                                              # pre-order bisection at midpoints
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from fractions import Fraction
from typing import TYPE_CHECKING, Any

import numpy as np

from verify.certify.boxtree import decode_box_tree
from verify.certify.certificate import assemble, exact_str, round_decimal
from verify.errors import InputError, Verdict
from verify.certify.outcome import CertifyOutcome, kernel_check_verified, kernel_jobs, kernel_progress, stage_lines
from verify.gains import load_model_and_gain
from verify.parallel import Engine, InProcess, Shared

if TYPE_CHECKING:  # pragma: no cover
    from verify.gains import Gain
    from verify.model import FlatModel

log = logging.getLogger(__name__)

__all__ = ["certify_direct_model", "certify_direct_objects", "direct_proof"]

#: Significant digits of the certified level (rounded down) and of level_upper (rounded up).
#: Rounding down keeps the proof valid (a smaller ellipsoid); more digits keeps it tighter.
LEVEL_DIGITS = 12


class _NoNetwork:
    """Stand-in for :func:`verify.certify.certificate.assemble`'s network (the direct method has none)."""

    def to_dict(self) -> dict[str, Any]:
        return {}


def _tangent_bound(P: Sequence[Sequence[Fraction]], lo: Sequence[Fraction], hi: Sequence[Fraction],
                   z0: Sequence[Fraction]) -> Fraction:
    """min over the box of 2 z0'Pz - z0'Pz0 (exact): a lower bound of z'Pz on the box."""
    n = len(z0)
    g = [2 * sum((P[i][j] * z0[j] for j in range(n)), Fraction(0)) for i in range(n)]
    q0 = sum((z0[i] * P[i][j] * z0[j] for i in range(n) for j in range(n)), Fraction(0))
    return sum((min(gi * a, gi * b) for gi, a, b in zip(g, lo, hi)), Fraction(0)) - q0


class _ProofSetup:
    """What the leaves of a direct tree need for their tangent bounds (built once per process)."""

    def __init__(self, P: Sequence[Sequence[Fraction]], level: Fraction) -> None:
        self.P_q = [[Fraction(x) for x in row] for row in P]
        self.P_f = np.array([[float(x) for x in row] for row in self.P_q])
        self.level = level


def _outside_leaf(S: _ProofSetup, box: tuple[tuple[float, ...], tuple[float, ...]]) -> dict[str, Any] | None:
    """An ``outside`` leaf's object (its tangent point, short if that suffices), or None if even the
    exact minimiser's tangent bound does not exceed the level."""
    from verify.direct import box_qp as _box_qp

    lo, hi = np.array(box[0]), np.array(box[1])
    z0 = _box_qp(S.P_f, lo, hi)
    lo_q, hi_q = [Fraction(x) for x in box[0]], [Fraction(x) for x in box[1]]
    short = [repr(float(x)) for x in z0]
    if _tangent_bound(S.P_q, lo_q, hi_q, [Fraction(s) for s in short]) > S.level:
        return {"kind": "outside", "z0": short}
    full = [exact_str(Fraction(float(x))) for x in z0]
    if not _tangent_bound(S.P_q, lo_q, hi_q, [Fraction(s) for s in full]) > S.level:
        return None
    return {"kind": "outside", "z0": full}


#: Estimated seconds of one outside leaf's tangent bound (sizes work units only).
_LEAF_COST = 1e-4


def direct_proof(gain: Gain, level: Fraction, tree: Sequence[int], leaf_kinds: Sequence[str],
                 root_lower: np.ndarray, root_upper: np.ndarray, engine: Engine | None = None) -> list[Any]:
    """The certificate's ``proof.direct_tree``: ``tree`` with each leaf replaced by its object
    (the outside leaves' tangent points computed on ``engine``, default in process: the same on any).

    Raises
    ------
    InputError
        An ``outside`` leaf whose tangent bound does not exceed ``level`` even with the exact
        minimiser (the tree does not prove this level).
    """
    eng = engine if engine is not None else InProcess()
    boxes = decode_box_tree(list(tree), root_lower, root_upper, where="direct tree")  # midpoints exact: dyadic roots
    kinds = list(leaf_kinds)
    outside = [(tuple(float(x) for x in lo), tuple(float(x) for x in hi))
               for lo, hi, kind in zip(boxes.lower, boxes.upper, kinds) if kind != "inside"]
    recipe = ([[str(x) for x in row] for row in gain.P_exact], level)
    setup = _ProofSetup(*recipe)
    objs = iter(eng.map(_outside_leaf, Shared.of(setup, _ProofSetup, *recipe), outside, cost=_LEAF_COST))
    boxes_out = iter(outside)
    out: list[Any] = []
    k = 0
    for t in tree:
        if t != -1:
            out.append(int(t))
            continue
        kind = kinds[k]
        k += 1
        if kind == "inside":
            out.append({"kind": "inside"})
            continue
        obj = next(objs)
        lo, hi = next(boxes_out)
        if obj is None:
            raise InputError(f"direct tree: outside leaf {list(lo)}..{list(hi)} meets E(P, {level})")
        out.append(obj)
    return out


def _drop_level_upper(cert: dict[str, Any], exc: Exception) -> None:
    # the witness is informative only: drop it, the proof stands without
    log.warning("dropping level_upper, which the kernel rejects: %s", exc)
    cert["level_upper"] = None


def certify_direct_model(
    model_name: str,
    *,
    config: str | None = None,
    gain_name: str | None = None,
    rel_tol: float = 1e-3,
    max_boxes: int | None = None,
    engine: Engine | None = None,
    on_line: Callable[[str], None] | None = None,
    progress: Callable[[str, float], None] | None = None,
) -> CertifyOutcome:
    """Certify the largest level directly on phi_u and write it as a ``method: "direct"`` certificate:
    load the model and its gain, then :func:`certify_direct_objects`.

    Parameters
    ----------
    model_name, config, gain_name
        As for ``verify certify`` (the configuration only changes the model's metadata here: the
        direct method uses no workspace or network).
    rel_tol, max_boxes, engine, on_line, progress
        As for :func:`certify_direct_objects`.

    Returns
    -------
    CertifyOutcome
        ``"verified"`` only if the trusted kernel accepts the certificate; ``"inconclusive"`` (with a
        reason) when nothing could be certified or the kernel rejects it. Never raises on a failed
        proof; raises :class:`verify.errors.VerifyError` on bad input.
    """
    t0 = time.perf_counter()
    model, gain = load_model_and_gain(model_name, config=config, gain_name=gain_name)
    return certify_direct_objects(model, gain, rel_tol=rel_tol, max_boxes=max_boxes, engine=engine, on_line=on_line, progress=progress,
                                  timings={"load": time.perf_counter() - t0})


def certify_direct_objects(
    model: FlatModel,
    gain: Gain,
    *,
    rel_tol: float = 1e-3,
    max_boxes: int | None = None,
    engine: Engine | None = None,
    on_line: Callable[[str], None] | None = None,
    progress: Callable[[str, float], None] | None = None,
    timings: dict[str, float] | None = None,
) -> CertifyOutcome:
    """The direct route (the module docstring) on objects: a validated model and gain.

    Parameters
    ----------
    model : FlatModel
        A single-input model (loaded or defined in Python).
    gain : Gain
        A gain for the model's (A, B) (validated again here, exactly).
    rel_tol : float
        Target relative gap between the certified and the refuted level, in (0, 1)
        (:func:`verify.direct.direct_level`).
    max_boxes : int, optional
        The box budget of the search (default :data:`verify.direct.DIRECT_MAX_BOXES`); beyond it the
        certified level is valid but further from the refuted one (the lines say so). Recorded in the
        summary when not the default.
    engine : Engine, optional
        Where the boxes are resolved (:mod:`verify.parallel`); the certificate is the same on any engine.
    on_line : callable(str) -> None, optional
        Called with each stage line as it is appended.
    progress : callable(str, float) -> None, optional
        ``progress(stage, fraction)``: the box tree (``"direct box tree"``) and the kernel's check
        (``"kernel check"``); display only.
    timings : dict, optional
        Seconds per stage measured before (``load``); the stages' are added to it.

    Returns
    -------
    CertifyOutcome
        As for :func:`certify_direct_model`.

    Raises
    ------
    verify.errors.VerifyError
        A model with m > 1 inputs, a gain of other dimensions or one that fails exact validation,
        ``rel_tol`` outside (0, 1).
    """
    from verify.direct import direct_level
    from verify.gains import Gain, validate_gain
    from verify.model import FlatModel

    if not isinstance(model, FlatModel):
        raise InputError(f"model: expected a FlatModel, found {type(model).__name__}")
    if not isinstance(gain, Gain):
        raise InputError(f"gain: expected a Gain, found {type(gain).__name__}")
    if isinstance(rel_tol, bool) or not isinstance(rel_tol, (int, float)) or not 0 < rel_tol < 1:
        raise InputError(f"rel_tol: expected a number in (0, 1), found {rel_tol!r}")
    from verify.direct import DIRECT_MAX_BOXES

    if max_boxes is None:
        max_boxes = DIRECT_MAX_BOXES
    if isinstance(max_boxes, bool) or not isinstance(max_boxes, int) or max_boxes < 1:
        raise InputError(f"max_boxes: expected a positive integer, found {max_boxes!r}")
    timings = {} if timings is None else timings
    lines = stage_lines(None, on_line)
    if model.m > 1:
        raise InputError(f"--method direct: the direct route is implemented for single-input models; {model.name} has "
                         f"{model.m} inputs (certify it with its networks: verify certify {model.name})")
    validate_gain(model.A, model.B, gain)
    lines.append(f"model {model.name}" + (f" (config {model.config})" if model.config else "") +
                 f", gain {gain.name} ({gain.kind}), method direct (box tree on phi_u, no network)")

    t = time.perf_counter()
    res = direct_level(model, gain, rel_tol=rel_tol, max_boxes=max_boxes, engine=engine,
                       progress=None if progress is None else (lambda f: progress("direct box tree", f)))
    timings["direct_level"] = time.perf_counter() - t
    kinds = list(res.leaf_kinds)
    summary: dict[str, Any] = {
        "method": "direct",
        "search": res.method,
        "certified_level_found": res.certified_level,
        "refuted_level": res.refuted_level,
        "ray_cast_limit": res.ray_cast.limit,
        "ratio_to_ray_cast": res.ratio,
        "rel_gap": res.rel_gap,
        "rel_tol": rel_tol,
        "converged": res.converged,
        "boxes": res.boxes,
        "leaves": {"total": len(kinds), "inside": kinds.count("inside"), "outside": kinds.count("outside")},
        "gain_notes": list(gain.notes),
    }
    if max_boxes != DIRECT_MAX_BOXES:  # (not written at the default: earlier certificates stay byte-identical)
        summary["max_boxes"] = max_boxes
    cx = res.counterexample
    level_upper = {"value": round_decimal(cx.q, LEVEL_DIGITS, up=True),
                   "point": [exact_str(Fraction(float(x))) for x in cx.z]}
    status, reason = Verdict.VERIFIED, None
    level_str = round_decimal(res.certified_level, LEVEL_DIGITS, up=False)
    proof: dict[str, Any] = {}
    t = time.perf_counter()
    if res.certified_level <= 0 or not res.tree:
        status, reason, level_str = Verdict.INCONCLUSIVE, "the branch and bound certified no positive level within its budget", "0"
    else:
        proof = {"direct_root": {"lower": [exact_str(Fraction(float(x))) for x in res.root_lower],
                                 "upper": [exact_str(Fraction(float(x))) for x in res.root_upper]}}
        try:
            proof["direct_tree"] = direct_proof(gain, Fraction(level_str), res.tree, kinds, res.root_lower, res.root_upper,
                                                engine=engine)
        except InputError as exc:
            status, reason, proof = Verdict.INCONCLUSIVE, str(exc), {}
    timings["proof"] = time.perf_counter() - t
    lines.append(f"direct level certified {level_str} (refuted {level_upper['value']}, ray cast {res.ray_cast.limit:.10g}, "
                 f"gap {res.rel_gap:.2e}); {len(kinds)} leaves ({summary['leaves']['inside']} inside), {res.boxes} boxes")
    if not res.converged:
        lines.append(f"note: the gap {res.rel_gap:.2e} exceeds rel_tol {rel_tol:g} (box budget); the level is valid but looser")

    cert = assemble(model=model, network=_NoNetwork(), gain=gain, workspace=([], []), epsilon="0",
                    epsilon_lower=None, level=level_str, level_upper=level_upper, status=status.value,
                    proof=proof, summary=summary, reason=reason)
    cert["network"] = None
    cert["workspace"] = None
    cert["method"] = "direct"

    t = time.perf_counter()
    status, reason = kernel_check_verified(cert, status, reason, _drop_level_upper, kernel_jobs(engine),
                                           progress=None if progress is None else kernel_progress(progress))
    timings["kernel_check"] = time.perf_counter() - t
    lines.append(f"level certified: {level_str}; status {status.value}" + (f" ({reason})" if reason else ""))
    return CertifyOutcome(certificate=cert, status=status, lines=tuple(lines), timings=timings)
