"""The report's figures (matplotlib, object-oriented API, Agg canvas: no pyplot, no global state).

matplotlib is imported here only, and this module is imported only when a report is written.
Each ``fig_*`` function draws one PNG from a :class:`~verify.report.data.Subject` and its
:class:`~verify.report.analysis.Analysis` and returns a caption, or raises :class:`Skip` when the
figure does not apply (e.g. no gain, or a dimension it cannot draw).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from verify.errors import DomainError, InputError
from verify.report import geometry as geo
from verify.report.analysis import Analysis, tightness
from verify.report.data import Subject

try:  # matplotlib is an optional dependency (extra "report")
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Polygon as MplPolygon
    from matplotlib.patches import Rectangle
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection  # noqa: F401 (registers 3d)
except ImportError as _exc:  # pragma: no cover - depends on the install
    raise InputError("verify report needs matplotlib: pip install 'flatcert[report]'") from _exc

#: Style of the report's figures, applied around each drawing (the user's rcParams are untouched).
RC: dict[str, Any] = {"font.size": 9, "axes.titlesize": 10, "savefig.dpi": 110, "figure.dpi": 110, "image.cmap": "viridis"}

COLORS = ("#4C72B0", "#DD8452", "#55A868", "#C44E52", "#8172B3", "#937860", "#DA8BC3", "#8C8C8C",
          "#CCB974", "#64B5CD")


#: Slices of Z_K are taken through (1 - this) times the touch point, inside the set.
SLICE_INSET = 0.01


def style() -> Any:
    """Context manager applying :data:`RC`."""
    return matplotlib.rc_context(RC)  # type: ignore[arg-type]


class Skip(Exception):
    """The figure does not apply to this subject (the message says why)."""


#: The parameters, return value and exception every ``fig_*`` function shares (added to its docstring).
_FIGURE_DOC = """
    Parameters
    ----------
    subject
        The certificate (or audit) read into plain objects.
    an
        The report's computations on it.
    path
        The PNG file to write.

    Returns
    -------
    str
        The figure's caption.

    Raises
    ------
    Skip
        When the figure does not apply to this subject (the message says why).
    """


def _figure_doc(func: Any) -> Any:
    func.__doc__ = f"{func.__doc__}\n{_FIGURE_DOC}"
    return func


def _color(i: int) -> str:
    return COLORS[i % len(COLORS)]


def _figure(w: float, h: float) -> Any:
    fig = Figure(figsize=(w, h), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Any, path: Path) -> None:
    fig.savefig(path, format="png", metadata={"Software": None})


def _label_z(ax: Any, a: int, b: int) -> None:
    ax.set_xlabel(f"z{a + 1}")
    ax.set_ylabel(f"z{b + 1}")


def _names(subject: Subject) -> tuple[str, ...]:
    assert subject.network is not None
    return subject.network.inputs


def _target(subject: Subject, X: np.ndarray) -> np.ndarray:
    """phi_u / u_scale at rows X, NaN where undefined."""
    assert subject.model is not None
    try:
        return np.asarray(subject.model.target(X), dtype=float)
    except DomainError:
        out = np.full(len(X), np.nan)
        for k in range(len(X)):
            try:
                out[k] = float(subject.model.target(X[k:k + 1])[0])
            except DomainError:
                pass
        return out


def _slice_grid(subject: Subject, axes: tuple[int, int], fixed: np.ndarray, res: int = 121) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    i, j = axes
    xs = np.linspace(subject.lower[i], subject.upper[i], res)
    ys = np.linspace(subject.lower[j], subject.upper[j], res)
    GX, GY = np.meshgrid(xs, ys)
    X = np.tile(fixed, (GX.size, 1))
    X[:, i] = GX.ravel()
    X[:, j] = GY.ravel()
    return GX, GY, X


def _poly(ax: Any, poly: np.ndarray, **kw: Any) -> None:
    if len(poly) >= 3:
        ax.add_patch(MplPolygon(poly, closed=True, **kw))


# ------------------------------------------------------------------------------------------------
# Fig. IllusAircraftCellEnum: the network against phi_u, and the tightened set V~
# ------------------------------------------------------------------------------------------------
@_figure_doc
def fig_network(subject: Subject, an: Analysis, path: Path) -> str:
    """Draw the network's output over the workspace against the input bound (``fig_network.png``)."""
    net = subject.network
    if net is None:
        raise Skip("direct certificate: no network")
    d = net.n_inputs
    names = _names(subject)
    bound = subject.bound
    have_model = subject.model is not None
    if d == 1:
        raise Skip("one network input: nothing to slice")
    if d == 2:
        fig = _figure(10.5, 4.4)
        ax3 = fig.add_subplot(1, 2, 1, projection="3d")
        GX, GY, X = _slice_grid(subject, (0, 1), np.zeros(2), res=61)
        N = net.forward(X).reshape(GX.shape)
        ax3.plot_surface(GX, GY, N, cmap="viridis", alpha=0.85, linewidth=0, antialiased=True)
        if have_model:
            T = _target(subject, X).reshape(GX.shape)
            ax3.plot_wireframe(GX, GY, T, rstride=6, cstride=6, color="k", linewidth=0.4)
        if bound is not None:
            for s in (1, -1):
                ax3.plot_surface(GX, GY, np.full_like(GX, s * bound), color="r", alpha=0.12, linewidth=0)
        ax3.set_xlabel(names[0])
        ax3.set_ylabel(names[1])
        ax3.set_zlabel("output")
        ax3.set_title("network (surface) vs phi_u/u_scale (wireframe),\nplanes at ±(u_bar/u_scale − ε)")
        ax = fig.add_subplot(1, 2, 2)
        _draw_vtilde(ax, subject, an, (0, 1), np.zeros(2), with_model=have_model)
        ax.set_title(f"V~ = {{|N| ≤ {bound:.6g}}}: {len(an.vtilde or [])} pieces" if bound is not None else "regions")
        _save(fig, path)
        return ("Left: the network output over the workspace (surface) against the target phi_u/u_scale (wireframe); "
                "the translucent planes are the tightened bounds ±(u_bar/u_scale − ε). Right: the tightened set V~ as "
                "a union of polytopes, one colour per activation region (dashed: region boundaries; black dashed: "
                "the exact constraint |phi_u| = u_bar). Paper Fig. IllusAircraftCellEnum.")
    # d >= 3: slices along the third input, the others beyond the first two fixed at 0
    k = 2
    vals = [0.5 * subject.lower[k], 0.0, 0.5 * subject.upper[k]]
    fig = _figure(12.0, 7.6)
    for col, val in enumerate(vals):
        fixed = np.zeros(d)
        fixed[k] = val
        GX, GY, X = _slice_grid(subject, (0, 1), fixed)
        N = net.forward(X).reshape(GX.shape)
        ax = fig.add_subplot(2, 3, col + 1)
        pcm = ax.pcolormesh(GX, GY, N, shading="auto")
        levels = np.linspace(float(N.min()), float(N.max()), 9)[1:-1]
        if levels.size and levels[-1] > levels[0]:
            ax.contour(GX, GY, N, levels=levels, colors="k", linewidths=0.7)
            if have_model:
                T = _target(subject, X).reshape(GX.shape)
                ax.contour(GX, GY, T, levels=levels, colors="w", linewidths=0.9, linestyles="dashed")
        fig.colorbar(pcm, ax=ax, shrink=0.85)
        ax.set_title(f"network, {names[k]} = {val:.3g}")
        ax.set_xlabel(names[0])
        ax.set_ylabel(names[1])
        ax2 = fig.add_subplot(2, 3, col + 4)
        _draw_vtilde(ax2, subject, an, (0, 1), fixed, with_model=have_model)
        ax2.set_title(f"V~ slice, {names[k]} = {val:.3g}")
    _save(fig, path)
    others = " (other inputs at 0)" if d > 3 else ""
    return (f"Slices at {names[k]} = {', '.join(f'{v:.3g}' for v in vals)}{others}. Top: the network output (colour, "
            "black level lines) against phi_u/u_scale (white dashed level lines at the same values). Bottom: the "
            "tightened set V~ = {|N| ≤ u_bar/u_scale − ε}, one colour per activation region (thin dashed: region "
            "boundaries; black dashed: the exact constraint |phi_u| = u_bar). Paper Fig. IllusAircraftCellEnum, "
            "sliced for a 3-input network.")


def _draw_vtilde(ax: Any, subject: Subject, an: Analysis, axes: tuple[int, int], fixed: np.ndarray, *,
                 with_model: bool) -> None:
    i, j = axes
    net = subject.network
    assert net is not None
    lo2 = (subject.lower[i], subject.lower[j])
    hi2 = (subject.upper[i], subject.upper[j])
    regs = an.regions or []
    for r, reg in enumerate(regs):
        poly = geo.slice_polygon(reg.polytope.A, reg.polytope.b, axes, fixed, lo2, hi2)
        _poly(ax, poly, facecolor=_color(r), alpha=0.12, edgecolor="0.4", linestyle="--", linewidth=0.6)
    pats = [reg.pattern for reg in regs]
    for piece in an.vtilde or []:
        # colour a piece like the region it came from (the region containing its interior point)
        r = 0
        ip = piece.vertices.mean(axis=0) if piece.vertices is not None and len(piece.vertices) else None
        if ip is not None and an.regions is not None:
            pat = tuple(net.pattern(ip))
            r = pats.index(pat) if pat in pats else 0
        poly = geo.slice_polygon(piece.A, piece.b, axes, fixed, lo2, hi2)
        _poly(ax, poly, facecolor=_color(r), alpha=0.75, edgecolor="k", linewidth=0.6)
    if with_model and subject.model is not None:
        GX, GY, X = _slice_grid(subject, axes, fixed)
        T = _target(subject, X).reshape(GX.shape) * subject.u_scale
        ub = subject.u_bar
        if np.nanmin(T) < -ub or np.nanmax(T) > ub:
            ax.contour(GX, GY, T, levels=[-ub, ub], colors="k", linestyles="dashed", linewidths=1.0)
    ax.set_xlim(lo2[0], hi2[0])
    ax.set_ylim(lo2[1], hi2[1])
    ax.set_xlabel(net.inputs[i])
    ax.set_ylabel(net.inputs[j])


# ------------------------------------------------------------------------------------------------
# Fig. Quad1DBall: Z_K, its boundary and the ellipsoid
# ------------------------------------------------------------------------------------------------
def _record_point(record: Mapping[str, Any] | None) -> np.ndarray | None:
    """The ``point`` of a certificate record (``level_upper``, ``epsilon_lower``) as floats, or
    None when the record or its point is missing or not numeric."""
    if record is None or record.get("point") is None:
        return None
    try:
        return np.array([float(x) for x in record["point"]])
    except (TypeError, ValueError):
        return None


def _touch_point(subject: Subject) -> np.ndarray | None:
    """The point that bounds the level from above (``level_upper.point``), if recorded."""
    return _record_point(subject.level_upper)


def _zk_box(subject: Subject, an: Analysis) -> tuple[np.ndarray, np.ndarray]:
    """A drawing box in z: the pieces' vertices when known, else twice the ellipsoid's box."""
    assert subject.gain is not None
    P = np.asarray(subject.gain.P)
    c = subject.level if subject.level and subject.level > 0 else 1.0
    r = np.sqrt(c * np.diag(np.linalg.inv(P)))
    Vs = [p.vertices for p in an.zk or [] if p.vertices is not None and len(p.vertices)]
    if Vs and len(Vs) == len(an.zk or []):
        V = np.vstack(Vs)
        lo, hi = V.min(axis=0), V.max(axis=0)
        pad = 0.04 * (hi - lo)
        return np.minimum(lo - pad, -1.1 * r), np.maximum(hi + pad, 1.1 * r)
    return -2.0 * r, 2.0 * r


def _ellipsoid_view(P: np.ndarray, level: float, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """View limits around E(P, level): its bounding box enlarged by 30 %, within the drawing box."""
    if level <= 0:
        return lo, hi
    r = 1.3 * np.sqrt(level * np.diag(np.linalg.inv(P)))
    return np.maximum(-r, lo), np.minimum(r, hi)


def _facet_kind(label: str) -> tuple[str, str]:
    if label.startswith("output"):
        return "network bound |N| = u_bar/u_scale − ε", "#C44E52"
    if label.startswith(("lower", "upper")):
        return "workspace face", "#4C72B0"
    return "other", "#8C8C8C"


@_figure_doc
def fig_zk(subject: Subject, an: Analysis, path: Path) -> str:
    """Draw the set Z_K (where the network bound holds) with the certified ellipsoid E(P, level) inside it."""
    if subject.gain is None or an.zk is None:
        raise Skip(an.skipped.get("zk", "no gain"))
    n = subject.gain.n
    P = np.asarray(subject.gain.P)
    level = subject.level or 0.0
    zstar = _touch_point(subject)
    lo, hi = _zk_box(subject, an)
    names = [f"z{i + 1}" for i in range(n)]
    nb = len(an.boundary or [])
    seen: set[str] = set()  # facet kinds already in the legend
    if n == 2:
        fig = _figure(12.0, 4.0)
        axs = [fig.add_subplot(1, 3, k + 1) for k in range(3)]
        for r, piece in enumerate(an.zk):
            poly = geo.slice_polygon(piece.A, piece.b, (0, 1), np.zeros(2), lo, hi)
            _poly(axs[0], poly, facecolor=_color(r), alpha=0.7, edgecolor="k", linewidth=0.6)
            _poly(axs[2], poly, facecolor=_color(r), alpha=0.25, edgecolor="none")
        for f in an.boundary or []:
            seg = geo.segment_on_line(f.normal, f.offset, f.inequalities.A, f.inequalities.b, f.point,
                                      float(np.linalg.norm(hi - lo)))
            BA, Bb = geo.box_rows(lo, hi)
            seg = geo.clip_by(seg, BA, Bb) if len(seg) == 2 else seg
            if len(seg) == 2:
                kind, col = _facet_kind(f.label)
                axs[1].plot(seg[:, 0], seg[:, 1], color=col, linewidth=1.8, label=None if kind in seen else kind)
                axs[2].plot(seg[:, 0], seg[:, 1], color=col, linewidth=1.0)
                seen.add(kind)
        ell = geo.ellipse_outline(P, level)
        if len(ell):
            axs[2].fill(ell[:, 0], ell[:, 1], color="#55A868", alpha=0.5, label=f"E(P, {level:.6g})")
            axs[2].plot(ell[:, 0], ell[:, 1], color="#2F6B3A", linewidth=1.2)
        if zstar is not None:
            axs[2].plot(*zstar, "k*", markersize=9, label="touch point (level_upper)")
        titles = (f"Z_K: {len(an.zk)} pieces", f"boundary of Z_K: {nb} facet parts", "E(P, level) ⊂ Z_K (zoom)")
        zlo, zhi = _ellipsoid_view(P, level, lo, hi)
        for k, (ax, t) in enumerate(zip(axs, titles)):
            ax.set_xlim(lo[0] if k < 2 else zlo[0], hi[0] if k < 2 else zhi[0])
            ax.set_ylim(lo[1] if k < 2 else zlo[1], hi[1] if k < 2 else zhi[1])
            ax.set_xlabel(names[0])
            ax.set_ylabel(names[1])
            ax.set_title(t)
        axs[1].legend(loc="lower left", fontsize=7)
        axs[2].legend(loc="lower left", fontsize=7)
        _save(fig, path)
        return ("Left: Z_K = {z : (z, Kz) ∈ V~}, one colour per piece. Middle: its boundary (facets shared by two "
                "pieces of the union are not boundary). Right: the certified ellipsoid E(P, level) inside Z_K and "
                "the point where the level is attained. Paper Fig. Quad1DBall.")
    if n != 3:
        raise Skip(f"Z_K is {n}-dimensional: only 2-D and 3-D sets are drawn")
    fig = _figure(13.0, 4.6)
    axs = [fig.add_subplot(1, 3, k + 1, projection="3d") for k in range(3)]
    for r, piece in enumerate(an.zk):
        faces = geo.polytope_faces(piece.A, piece.b, lo, hi)
        if faces:
            axs[0].add_collection3d(Poly3DCollection(faces, facecolor=_color(r), alpha=0.30, edgecolor="k",
                                                     linewidths=0.3))
    BA, Bb = geo.box_rows(lo, hi)
    zlo, zhi = _ellipsoid_view(P, level, lo, hi)
    ZA, Zb = geo.box_rows(zlo, zhi)
    ext = float(np.linalg.norm(hi - lo))
    for f in an.boundary or []:
        A = np.vstack([f.inequalities.A, BA])
        b = np.concatenate([f.inequalities.b, Bb])
        poly = geo.plane_polygon(f.normal, f.offset, A, b, f.point, ext)
        if len(poly) >= 3:
            kind, col = _facet_kind(f.label)
            axs[1].add_collection3d(Poly3DCollection([poly], facecolor=col, alpha=0.45, edgecolor="k", linewidths=0.3))
            zoomed = geo.clip_by(poly, ZA, Zb)  # 3-D axes do not clip: cut to the zoomed view
            if len(zoomed) >= 3:
                axs[2].add_collection3d(Poly3DCollection([zoomed], facecolor=col, alpha=0.10, edgecolor="0.5",
                                                         linewidths=0.2))
            seen.add(kind)
    if level > 0:
        X, Y, Z = geo.ellipsoid_surface(P, level)
        axs[2].plot_surface(X, Y, Z, color="#55A868", alpha=0.55, linewidth=0)
    if zstar is not None:
        axs[2].scatter([zstar[0]], [zstar[1]], [zstar[2]], color="k", marker="*", s=60)
    titles = (f"Z_K: {len(an.zk)} pieces", f"boundary: {nb} facet parts\n(red: network bound, blue: workspace)",
              f"E(P, {level:.6g}) ⊂ Z_K (zoom)")
    for k, (ax, t) in enumerate(zip(axs, titles)):
        a, b = (lo, hi) if k < 2 else (zlo, zhi)
        ax.set_xlim(a[0], b[0])
        ax.set_ylim(a[1], b[1])
        ax.set_zlim(a[2], b[2])
        ax.set_xlabel(names[0])
        ax.set_ylabel(names[1])
        ax.set_zlabel(names[2])
        ax.set_title(t)
    _save(fig, path)
    return ("Left: Z_K = {z : (z, Kz) ∈ V~} in the flat coordinates, one colour per piece. Middle: its boundary "
            "(red: the network's tightened bound, blue: the workspace faces; facets shared by two pieces are not "
            "boundary). Right: the certified ellipsoid E(P, level) inside Z_K; the star is the point where the level "
            "is attained (level_upper). Paper Fig. Quad1DBall.")


@_figure_doc
def fig_zk_slices(subject: Subject, an: Analysis, path: Path) -> str:
    """Draw slices of a 3-D Z_K with the certified ellipsoid, through its touching point."""
    if subject.gain is None or an.zk is None:
        raise Skip(an.skipped.get("zk", "no gain"))
    n = subject.gain.n
    if n != 3:
        raise Skip("slices are drawn for 3-D Z_K only")
    P = np.asarray(subject.gain.P)
    level = subject.level or 0.0
    zstar = _touch_point(subject)
    # just inside the touch point: a slice exactly through it may lie on a face of Z_K (empty)
    through = (1.0 - SLICE_INSET) * zstar if zstar is not None else np.zeros(n)
    lo, hi = _zk_box(subject, an)
    fig = _figure(12.0, 4.0)
    for k in range(3):
        axes = tuple(a for a in range(3) if a != k)
        ax = fig.add_subplot(1, 3, k + 1)
        lo2 = (lo[axes[0]], lo[axes[1]])
        hi2 = (hi[axes[0]], hi[axes[1]])
        for r, piece in enumerate(an.zk):
            poly = geo.slice_polygon(piece.A, piece.b, axes, through, lo2, hi2)  # type: ignore[arg-type]
            _poly(ax, poly, facecolor=_color(r), alpha=0.45, edgecolor="k", linewidth=0.5)
        ell = geo.ellipsoid_slice(P, level, axes, through)  # type: ignore[arg-type]
        if len(ell):
            ax.plot(ell[:, 0], ell[:, 1], color="#2F6B3A", linewidth=1.5)
        if zstar is not None:
            ax.plot(zstar[axes[0]], zstar[axes[1]], "k*", markersize=9)
        ax.set_xlim(lo2[0], hi2[0])
        ax.set_ylim(lo2[1], hi2[1])
        _label_z(ax, axes[0], axes[1])
        ax.set_title(f"slice z{k + 1} = {through[k]:.4g}")
    _save(fig, path)
    where = (f"the touch point (star) scaled by {1 - SLICE_INSET:g} (just inside)" if zstar is not None
             else "the origin")
    return (f"Slices of Z_K (pieces in colour) and of the ellipsoid E(P, level) (green outline) through {where}, "
            "one coordinate fixed per panel: the ellipsoid touches the boundary of Z_K where the level is attained.")


# ------------------------------------------------------------------------------------------------
# Fig. InvarianceTest: trajectories in the original coordinates
# ------------------------------------------------------------------------------------------------
@_figure_doc
def fig_invariance(subject: Subject, an: Analysis, path: Path) -> str:
    """Draw closed-loop trajectories from the boundary of E(P, level) with V along them (invariance by simulation)."""
    tr = an.trajectories
    if tr is None or subject.model is None or subject.gain is None:
        raise Skip(an.skipped.get("trajectories", an.skipped.get("invariance", "no gain or no system")))
    model = subject.model
    n = model.n
    P = np.asarray(subject.gain.P)
    sn = model.state_names
    fig = _figure(13.0, 4.2)
    if n == 3:
        ax = fig.add_subplot(1, 3, 1, projection="3d")
        X, Y, Z = geo.ellipsoid_surface(P, tr.level, res=24)
        pts = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)
        try:
            xs = np.asarray(model.phi_x(pts)).reshape(X.shape + (3,))
            ax.plot_wireframe(xs[..., 0], xs[..., 1], xs[..., 2], color="0.6", linewidth=0.3)
        except DomainError:
            pass
        for k in range(tr.x.shape[1]):
            ax.plot(tr.x[:, k, 0], tr.x[:, k, 1], tr.x[:, k, 2], color=_color(k), linewidth=1.0)
            ax.scatter([tr.x[0, k, 0]], [tr.x[0, k, 1]], [tr.x[0, k, 2]], color=_color(k), s=10)
        ax.set_xlabel(sn[0])
        ax.set_ylabel(sn[1])
        ax.set_zlabel(sn[2])
    elif n == 2:
        ax = fig.add_subplot(1, 3, 1)
        ell = geo.ellipse_outline(P, tr.level, points=300)
        try:
            xe = np.asarray(model.phi_x(ell))
            ax.plot(xe[:, 0], xe[:, 1], color="0.4", linewidth=1.2, label="boundary of X_K")
        except DomainError:
            pass
        for k in range(tr.x.shape[1]):
            ax.plot(tr.x[:, k, 0], tr.x[:, k, 1], color=_color(k), linewidth=1.0)
            ax.plot(tr.x[0, k, 0], tr.x[0, k, 1], "o", color=_color(k), markersize=3)
        ax.set_xlabel(sn[0])
        ax.set_ylabel(sn[1])
        ax.legend(loc="best", fontsize=7)
    else:
        raise Skip(f"{n}-dimensional state: trajectories are drawn for n = 2 or 3")
    ax.set_title(f"trajectories from the boundary of X_K\n(V_x = {tr.level:.6g})")
    ax2 = fig.add_subplot(1, 3, 2)
    ratio = tr.V / tr.level
    for k in range(ratio.shape[1]):
        ax2.plot(tr.t, ratio[:, k], color=_color(k), linewidth=0.9)
    ax2.plot(tr.t, np.exp(-tr.kappa * tr.t), "k--", linewidth=1.2, label="exp(−κ t)")
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel("V_x(x(t)) / level")
    ax2.set_ylim(0, 1.08)
    ax2.legend(loc="upper right", fontsize=7)
    ax2.set_title(f"decay at rate κ = {tr.kappa:g}")
    ax3 = fig.add_subplot(1, 3, 3)
    for k in range(tr.u.shape[1]):
        ax3.plot(tr.t, tr.u[:, k] / subject.u_bar, color=_color(k), linewidth=0.9)
    for s in (1, -1):
        ax3.axhline(s, color="r", linestyle="--", linewidth=1.0)
    ax3.set_xlabel("t [s]")
    ax3.set_ylabel(f"{model.input_name}(t) / u_bar")
    ax3.set_ylim(-1.15, 1.15)
    ax3.set_title("input μ_K(x(t)) against |u| ≤ u_bar")
    _save(fig, path)
    return (f"{tr.x.shape[1]} trajectories of the true nonlinear closed loop x' = f(x) + g(x) μ_K(x) from states on "
            "the boundary of X_K = {x : V_x(x) ≤ level}, in the original coordinates (left); V_x decays at least like "
            "exp(−κ t) (middle) and the input stays within ±u_bar (right). A simulation: evidence, not proof. Paper "
            "Fig. InvarianceTest.")


# ------------------------------------------------------------------------------------------------
# The error-bound proof at a glance
# ------------------------------------------------------------------------------------------------
def worst_leaf(subject: Subject) -> dict[str, Any] | None:
    """The worst leaf as recorded by the producer (summary.epsilon_certificate.worst_leaf)."""
    s = subject.summary.get("epsilon_certificate")
    w = s.get("worst_leaf") if isinstance(s, dict) else None
    if not isinstance(w, dict) or "lower" not in w or "upper" not in w:
        return None
    return w


@_figure_doc
def fig_epsilon(subject: Subject, an: Analysis, path: Path) -> str:
    """Draw the error-bound box tree: its leaves in the two inputs where they are finest, and the depth histogram."""
    tree, net = subject.tree, subject.network
    if tree is None or net is None:
        raise Skip("no box tree (proof.epsilon_tree) in the certificate")
    d = net.n_inputs
    names = _names(subject)
    # the two inputs along which the leaves are finest (mean log relative width): the kinks show there
    rel = (tree.upper - tree.lower) / np.maximum(subject.upper - subject.lower, 1e-300)
    order = np.argsort(np.log2(rel).mean(axis=0), kind="stable")
    axes = (int(min(order[:2])), int(max(order[:2]))) if d >= 2 else (0, 0)
    wit = _record_point(subject.epsilon_lower)
    wl = worst_leaf(subject)
    fig = _figure(13.0, 4.0)
    ax1 = fig.add_subplot(1, 3, 1)
    hist = tree.depth_histogram()
    ax1.bar(list(hist.keys()), list(hist.values()), color="#4C72B0")
    ax1.set_xlabel("depth (bisections)")
    ax1.set_ylabel("leaf boxes")
    ax1.set_yscale("log")
    ax1.set_title(f"{tree.leaves} leaves, depth ≤ {tree.max_depth}")
    ax2 = fig.add_subplot(1, 3, 2)
    if d >= 2:
        i, j = axes
        from matplotlib.colors import LogNorm

        centers = 0.5 * (tree.lower + tree.upper)
        H, xe, ye = np.histogram2d(centers[:, i], centers[:, j], bins=60,
                                   range=[[subject.lower[i], subject.upper[i]], [subject.lower[j], subject.upper[j]]])
        H = np.where(H > 0, H, np.nan)
        pcm = ax2.pcolormesh(xe, ye, H.T, cmap="viridis", norm=LogNorm(vmin=1, vmax=max(2.0, float(np.nanmax(H)))))
        fig.colorbar(pcm, ax=ax2, shrink=0.85, label="leaf boxes per cell")
        if wl is not None:
            wlo, whi = np.asarray(wl["lower"], dtype=float), np.asarray(wl["upper"], dtype=float)
            ax2.add_patch(Rectangle((wlo[i], wlo[j]), whi[i] - wlo[i], whi[j] - wlo[j], fill=False, edgecolor="r",
                                    linewidth=1.5))
            ax2.plot(0.5 * (wlo[i] + whi[i]), 0.5 * (wlo[j] + whi[j]), "o", markersize=9, markerfacecolor="none",
                     markeredgecolor="r", markeredgewidth=1.5, label="worst leaf", clip_on=False, zorder=5)
        if wit is not None:
            ax2.plot(wit[i], wit[j], "r*", markersize=11, label="witness", clip_on=False, zorder=6)
        ax2.set_xlim(subject.lower[i], subject.upper[i])
        ax2.set_ylim(subject.lower[j], subject.upper[j])
        ax2.set_xlabel(names[i])
        ax2.set_ylabel(names[j])
        ax2.legend(loc="lower left", fontsize=7)
        ax2.set_title("where the leaves are (projected)")
        ax3 = fig.add_subplot(1, 3, 3)
        if subject.model is not None:
            fixed = wit if wit is not None else np.zeros(d)
            GX, GY, X = _slice_grid(subject, axes, fixed, res=141)
            E = np.abs(_target(subject, X) - net.forward(X)).reshape(GX.shape)
            pcm = ax3.pcolormesh(GX, GY, E, shading="auto", cmap="magma")
            fig.colorbar(pcm, ax=ax3, shrink=0.85, label="|phi_u/u_scale − N|")
            if wit is not None:
                ax3.plot(wit[i], wit[j], "c*", markersize=11, clip_on=False, zorder=6)
            rest = [k for k in range(d) if k not in axes]
            where = ", ".join(f"{names[k]} = {fixed[k]:.4g}" for k in rest)
            ax3.set_title(f"error on the slice {where}" if where else "error")
            ax3.set_xlabel(names[i])
            ax3.set_ylabel(names[j])
    _save(fig, path)
    return ("The certified error bound at a glance. Left: leaves of the box tree by depth. Middle: where the boxes "
            "are (leaf centres counted per cell, projected on the two inputs along which the leaves are finest; small "
            "boxes crowd along the network's kinks), with the worst leaf (red box) and the witness (star). Right: the error "
            "|phi_u/u_scale − N| on the slice through the witness.")


# ------------------------------------------------------------------------------------------------
# Tightness: level against the exact-constraint limit
# ------------------------------------------------------------------------------------------------
def _phi_ratio(subject: Subject, Z: np.ndarray) -> np.ndarray:
    """|phi_u(z, Kz)| / u_bar at rows Z (NaN where phi_u is undefined)."""
    assert subject.model is not None and subject.gain is not None
    model, K = subject.model, np.asarray(subject.gain.K)
    try:
        u = np.asarray(model.phi_u(Z, Z @ K), dtype=float)
    except DomainError:
        u = np.full(len(Z), np.nan)
        for k in range(len(Z)):
            try:
                u[k] = float(model.phi_u(Z[k:k + 1], Z[k:k + 1] @ K)[0])
            except DomainError:
                pass
    return np.abs(u) / subject.u_bar


def _along(subject: Subject, direction: np.ndarray,
           cs: np.ndarray) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """|phi_u(z, Kz)|/u_bar, (|N(Tz)| + eps)/(u_bar/u_scale) (None without a network) and 'inside the
    workspace' along z = sqrt(c) d."""
    from verify.regions import flat_to_input_map

    assert subject.gain is not None and subject.model is not None and subject.epsilon is not None
    net = subject.network
    K = np.asarray(subject.gain.K)
    Z = np.sqrt(cs)[:, None] * direction[None, :]
    if net is None:
        return _phi_ratio(subject, Z), None, np.ones(len(Z), dtype=bool)
    T = flat_to_input_map(net.inputs, K)
    Xin = Z @ T.T
    exact = np.abs(_target(subject, Xin) * subject.u_scale) / subject.u_bar
    netb = (np.abs(net.forward(Xin)) + subject.epsilon) / (subject.u_bar / subject.u_scale)
    inside = np.all((Xin >= subject.lower - 1e-12) & (Xin <= subject.upper + 1e-12), axis=1)
    return exact, netb, inside


@_figure_doc
def fig_tightness(subject: Subject, an: Analysis, path: Path) -> str:
    """Draw the certified level against the exact-constraint limit found by ray casting."""
    if an.ray is None or subject.gain is None or subject.level is None or subject.model is None:
        raise Skip(an.skipped.get("ray", "no gain or no system"))
    P = np.asarray(subject.gain.P)
    ray = an.ray
    dirs = []
    zstar = _touch_point(subject)
    if zstar is not None and float(zstar @ P @ zstar) > 0:
        dirs.append(("direction of the level's witness z*", zstar / math.sqrt(float(zstar @ P @ zstar))))
    rp = np.asarray(ray.point)
    if float(rp @ P @ rp) > 0:
        dirs.append(("direction of the ray-cast limit", rp / math.sqrt(float(rp @ P @ rp))))
    cmax = 1.25 * max(ray.limit, subject.level)
    cs = np.linspace(0.0, cmax, 400)
    fig = _figure(6.5 * len(dirs), 3.8)
    for k, (label, dvec) in enumerate(dirs):
        ax = fig.add_subplot(1, len(dirs), k + 1)
        exact, netb, inside = _along(subject, dvec, cs)
        ax.plot(cs, exact, color="k", label="|phi_u(z, Kz)| / u_bar (exact)")
        if netb is not None:
            ax.plot(cs, netb, color="#C44E52", label="(|N| + ε) / (u_bar/u_scale) (certified)")
        out = ~inside
        if out.any():
            c_exit = cs[np.argmax(out)]
            ax.axvspan(c_exit, cmax, color="0.85", label="outside the workspace")
        ax.axhline(1.0, color="0.3", linestyle=":", linewidth=1.0)
        ax.axvline(subject.level, color="#55A868", linewidth=1.5, label=f"certified level {subject.level:.6g}")
        ax.axvline(ray.limit, color="#4C72B0", linestyle="--", linewidth=1.2, label=f"ray-cast limit {ray.limit:.6g}")
        ax.set_xlabel("level c (z = sqrt(c) d, d'Pd = 1)")
        ax.set_ylabel("constraint value (1 = bound)")
        ax.set_xlim(0, cmax)
        ax.set_title(label)
        ax.legend(loc="upper left", fontsize=7)
    _save(fig, path)
    ratio = tightness(subject, an)
    rs = f"{ratio:.4f}" if ratio is not None else "n/a"
    if subject.network is None:
        return (f"Tightness ratio level / exact-constraint limit = {rs}. Along two directions of the P-sphere: the "
                "exact constraint |phi_u(z, Kz)| / u_bar (black; 1 is the bound), the certified level (green, proven "
                "on phi_u itself by the direct method) and the ray-cast limit (blue dashed, an upper estimate of where "
                "the constraint binds).")
    return (f"Tightness ratio level / exact-constraint limit = {rs}. Along two directions of the P-sphere: the exact "
            "constraint |phi_u(z, Kz)| (black) against the certified network bound |N| + ε (red), both normalised "
            "so that 1 is the bound. The certified level (green) is where the first of the network bound or the "
            "workspace binds; the ray-cast limit (blue dashed) is an upper estimate of where the exact constraint "
            "binds, so the ratio is a lower estimate of the true tightness.")


# ------------------------------------------------------------------------------------------------
# Fig. AirCraftMultigains: PI sets for several kappa
# ------------------------------------------------------------------------------------------------
@_figure_doc
def fig_multigains(subject: Subject, an: Analysis, path: Path) -> str:
    """Draw the certified ellipsoids of several gain presets in one plot."""
    gl = an.multigains
    if not gl or subject.gain is None:
        raise Skip(an.skipped.get("multigains", "no gain"))
    n = subject.gain.n
    if n == 2:
        pairs: Sequence[tuple[int, int]] = [(0, 1)]
    elif n == 3:
        pairs = [(0, 1), (0, 2), (1, 2)]
    else:
        raise Skip(f"{n}-dimensional PI sets are not drawn")
    fig = _figure(4.6 * len(pairs), 4.2)
    for p_i, (a, b) in enumerate(pairs):
        ax = fig.add_subplot(1, len(pairs), p_i + 1)
        for k, g in enumerate(gl):
            if g.level is None or g.level <= 0:
                continue
            ell = geo.ellipse_outline(g.P, g.level) if n == 2 else geo.ellipsoid_projection(g.P, g.level, (a, b))
            vol = f", Vol = {g.volume:.4g}" if g.volume is not None else ""
            style = "-" if g.certified else "--"
            ax.plot(ell[:, 0], ell[:, 1], style, color=_color(k), linewidth=1.6 if g.certified else 1.1,
                    label=f"{g.label}{vol}" if p_i == 0 else None)
        _label_z(ax, a, b)
        ax.set_title("E(P, level)" + ("" if n == 2 else f" projected on (z{a + 1}, z{b + 1})"))
        if p_i == 0:
            ax.legend(loc="best", fontsize=7)
    _save(fig, path)
    return ("PI sets E(P, level) for LMI gains (eq:LMIGainPara, max log det) with several decay rates κ, with their "
            "volumes, for this certificate's network and ε (dashed: levels by per-region QPs, floating point, not "
            "certified; solid: the certificate's own gain and certified level). Paper Fig. AirCraftMultigains.")


# ------------------------------------------------------------------------------------------------
# Fig. CompareControllers (optional): simulations from `verify simulate`
# ------------------------------------------------------------------------------------------------
@_figure_doc
def fig_controllers(subject: Subject, an: Analysis, path: Path) -> str:
    """Draw the simulated closed-loop runs of the controllers (states and input) from the simulations file."""
    sims = an.simulations
    if not sims:
        raise Skip("no simulations file")
    runs = [r for r in sims["runs"] if r.get("applicable", True) is not False and r.get("t") and r.get("x")]
    if not runs:
        raise Skip("no applicable simulation run with a trajectory")
    cases = sorted({str(r.get("case", "?")) for r in runs})
    ctrls = sorted({str(r["controller"]) for r in runs})
    fig = _figure(11.0, 3.4 * len(cases))
    for ci, case in enumerate(cases):
        ax1 = fig.add_subplot(len(cases), 2, 2 * ci + 1)
        ax2 = fig.add_subplot(len(cases), 2, 2 * ci + 2)
        for r in runs:
            if str(r.get("case", "?")) != case:
                continue
            col = _color(ctrls.index(str(r["controller"])))
            t = np.asarray(r["t"], dtype=float)
            x = np.asarray(r["x"], dtype=float)
            ax1.plot(t[: len(x)], x[: len(t), 0], color=col, label=str(r["controller"]))
            if r.get("u") is not None:
                u = np.asarray(r["u"], dtype=float)
                ax2.step(t[: len(u)], u[: len(t)], where="post", color=col, label=str(r["controller"]))
        for s in (1, -1):
            ax2.axhline(s * subject.u_bar, color="r", linestyle="--", linewidth=1.0)
        ax1.set_title(f"case {case}: first state")
        ax2.set_title(f"case {case}: input (±u_bar dashed)")
        ax1.set_xlabel("t [s]")
        ax2.set_xlabel("t [s]")
        ax1.legend(loc="best", fontsize=7)
    _save(fig, path)
    return ("Closed-loop simulations of the controllers using the certificate (from the simulations file): the first "
            "state and the applied input against the bound. Paper Fig. CompareControllers.")


# ------------------------------------------------------------------------------------------------
# Direct-method certificates: the exact admissible set and the direct box tree
# ------------------------------------------------------------------------------------------------
@_figure_doc
def fig_direct(subject: Subject, an: Analysis, path: Path) -> str:
    """Draw the direct method's certified ellipsoid against the exact input constraint on phi_u."""
    if not subject.direct:
        raise Skip("not a direct-method certificate")
    if subject.gain is None or subject.model is None or not subject.level:
        raise Skip("no gain, system or level")
    P = np.asarray(subject.gain.P)
    n = P.shape[0]
    level = float(subject.level)
    zstar = _touch_point(subject)
    through = (1.0 - SLICE_INSET) * zstar if zstar is not None else np.zeros(n)
    r = 1.6 * np.sqrt(level * np.diag(np.linalg.inv(P)))
    planes = [(0, 1)] if n == 2 else [tuple(a for a in range(n) if a != k) for k in range(min(n, 3))]
    fig = _figure(4.3 * len(planes), 4.0)
    for p_i, axes in enumerate(planes):
        a, b = axes[0], axes[1]
        ax = fig.add_subplot(1, len(planes), p_i + 1)
        xs = np.linspace(-r[a], r[a], 161)
        ys = np.linspace(-r[b], r[b], 161)
        GX, GY = np.meshgrid(xs, ys)
        Z = np.tile(through, (GX.size, 1))
        Z[:, a] = GX.ravel()
        Z[:, b] = GY.ravel()
        R = _phi_ratio(subject, Z).reshape(GX.shape)
        ax.contourf(GX, GY, np.where(np.isfinite(R), R, 10.0), levels=[0.0, 1.0], colors=["#4C72B0"], alpha=0.35)
        ax.contour(GX, GY, np.where(np.isfinite(R), R, 10.0), levels=[1.0], colors="k", linewidths=1.0)
        ell = geo.ellipsoid_slice(P, level, (a, b), through) if n > 2 else geo.ellipse_outline(P, level)
        if len(ell):
            ax.plot(ell[:, 0], ell[:, 1], color="#2F6B3A", linewidth=1.5)
        if zstar is not None:
            ax.plot(zstar[a], zstar[b], "k*", markersize=9, clip_on=False)
        _label_z(ax, a, b)
        rest = [k for k in range(n) if k not in axes]
        ax.set_title("slice " + ", ".join(f"z{k + 1} = {through[k]:.4g}" for k in rest) if rest else "E(P, level)")
    _save(fig, path)
    return ("The exact admissible set {z : |phi_u(z, Kz)| ≤ u_bar} (blue, black boundary) and the ellipsoid E(P, level) "
            "certified on phi_u itself by the direct method (green), in slices through the point that bounds the level "
            "from above (star, scaled by 0.99).")


@_figure_doc
def fig_direct_tree(subject: Subject, an: Analysis, path: Path) -> str:
    """Draw the direct method's box tree: leaves inside and outside the admissible set."""
    tree = subject.direct_tree
    if tree is None or subject.gain is None:
        raise Skip("no direct tree (proof.direct_tree) in the certificate")
    kinds = np.array(tree.kinds)
    n = tree.lower.shape[1]
    fig = _figure(9.0 if n >= 2 else 4.5, 3.8)
    ax1 = fig.add_subplot(1, 2 if n >= 2 else 1, 1)
    depths = np.arange(tree.max_depth + 1)
    bottom = np.zeros(depths.size)
    for kind, col in (("inside", "#55A868"), ("outside", "#8C8C8C")):
        cnt = np.bincount(tree.depth[kinds == kind].astype(int), minlength=depths.size)[: depths.size]
        ax1.bar(depths, cnt, bottom=bottom, color=col, label=kind)
        bottom += cnt
    ax1.set_xlabel("depth (bisections)")
    ax1.set_ylabel("leaf boxes")
    ax1.legend(fontsize=7)
    ax1.set_title(f"{tree.leaves} leaves, depth ≤ {tree.max_depth}")
    if n >= 2:
        P = np.asarray(subject.gain.P)
        rel = (tree.upper - tree.lower) / np.maximum(tree.upper.max(axis=0) - tree.lower.min(axis=0), 1e-300)
        order = np.argsort(np.log2(rel).mean(axis=0), kind="stable")
        i, j = int(min(order[:2])), int(max(order[:2]))
        ax2 = fig.add_subplot(1, 2, 2)
        from matplotlib.colors import LogNorm

        centers = 0.5 * (tree.lower + tree.upper)
        ins = kinds == "inside"
        rng = [[float(tree.lower[:, i].min()), float(tree.upper[:, i].max())],
               [float(tree.lower[:, j].min()), float(tree.upper[:, j].max())]]
        H, xe, ye = np.histogram2d(centers[ins, i], centers[ins, j], bins=60, range=rng)
        H = np.where(H > 0, H, np.nan)
        pcm = ax2.pcolormesh(xe, ye, H.T, cmap="viridis",
                             norm=LogNorm(vmin=1, vmax=max(2.0, float(np.nanmax(H)) if np.isfinite(H).any() else 2.0)))
        fig.colorbar(pcm, ax=ax2, shrink=0.85, label="inside leaves per cell")
        ell = geo.ellipsoid_projection(P, float(subject.level or 0.0), (i, j)) if n > 2 else geo.ellipse_outline(
            P, float(subject.level or 0.0))
        if len(ell):
            ax2.plot(ell[:, 0], ell[:, 1], color="#C44E52", linewidth=1.2)
        _label_z(ax2, i, j)
        ax2.set_title("where the inside leaves are (projected)")
    _save(fig, path)
    return ("The direct proof at a glance: the root box around E(P, level) is bisected until every leaf is either "
            "outside the ellipsoid (tangent-plane bound) or inside the admissible set (rigorous enclosure of phi_u). "
            "Left: leaves by depth and kind. Right: where the inside leaves are, with the ellipsoid's shadow (red).")


FIGURES = (
    ("network", "The network against phi_u, and the tightened set V~", fig_network),
    ("zk", "Z_K, its boundary and the certified ellipsoid", fig_zk),
    ("zk_slices", "Slices through the touch point", fig_zk_slices),
    ("direct", "The exact admissible set and the ellipsoid certified on phi_u (direct method)", fig_direct),
    ("invariance", "Invariance in the original coordinates", fig_invariance),
    ("epsilon", "Box tree: depth, where the leaves are, the error around the witness", fig_epsilon),
    ("direct_tree", "The direct proof tree", fig_direct_tree),
    ("tightness", "Tightness: certified level against the exact-constraint limit", fig_tightness),
    ("multigains", "PI sets for several decay rates", fig_multigains),
    ("controllers", "Controller comparison", fig_controllers),
)
