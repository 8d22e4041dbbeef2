"""The report's figures (matplotlib, object-oriented API, Agg canvas: no pyplot, no global state).

matplotlib is imported here only, and this module is imported only when a report is written.
Each ``fig_*`` function draws one PNG from a :class:`~verify.report.data.Subject` and its
:class:`~verify.report.analysis.Analysis` and returns a caption, or raises :class:`Skip` when the
figure does not apply (e.g. no gain, or a dimension it cannot draw).

Slices and projections of the invariant set (n > 3, and every format-3 certificate)
-----------------------------------------------------------------------------------
Where Z_K cannot be drawn whole (n > 3, or m > 1 inputs, where it is an intersection of m unions),
:func:`fig_level_slices` and :func:`fig_level_projections` draw E(P, level) in at most
:data:`MAX_PLANES` coordinate planes each, chosen by :func:`plane_choice` from the witness of the
level z* (``level_upper.point``, where E(P, level) touches the boundary of the admissible set) and
the half-extents r_i = sqrt(level (P^-1)_ii) of the ellipsoid along each axis:

* **slices** through z*: the pairs (a, b) with the largest s_a^2 + s_b^2, s_i = |(P z*)_i| r_i,
  i.e. the planes holding most of the ellipsoid's outward normal at z* in units of its extent (a
  plane through z* tangent to E cuts it in one point; the plane holding the normal cuts it in the
  widest section, across which the ellipsoid meets the binding constraint). Each panel shows every
  constraint's violated set {|N_j(Tz)| > beta_j} (evaluated on a grid in the plane, v = Kz), the
  workspace, the section of E and z*;
* **projections**: the pairs with the largest u_a^2 + u_b^2, u_i = |z*_i| / r_i, the coordinates
  along which the witness lies relative to the ellipsoid's extent; each panel shows the shadow of
  E, its section through z*, z* and, per constraint, the boundary point of E of least margin.

Scores are compared after rounding to 9 significant digits, ties go to the lexicographically
smaller pair, pairs are drawn in rank order; n = 3 gives all three pairs, n = 2 the one plane
(and no projection); without a witness both rank by the extents r_i and slice through the origin.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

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


#: Colour of the input bounds ±u_bar (:func:`fig_controllers`, the input panels): a dark grey that
#: no trajectory or controller is drawn in.
BOUND_COLOR = "0.15"

#: The 3-D panels' box is drawn at this fraction of its cell (room for the axis labels).
ZOOM_3D = 0.82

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


def _axes3d(fig: Any, *args: Any) -> Any:
    """A 3-D Axes in ``fig.add_subplot(*args)``, its box shrunk to :data:`ZOOM_3D` of its cell:
    constrained layout does not see a 3-D Axes' labels, and the z label (drawn right of the box)
    would otherwise leave the canvas or run into the next panel."""
    from matplotlib.ticker import MaxNLocator

    ax = fig.add_subplot(*args, projection="3d")
    ax.set_box_aspect(None, zoom=ZOOM_3D)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):  # fewer ticks: a small box's tick labels do not crowd
        axis.set_major_locator(MaxNLocator(nbins=5))
    return ax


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
        ax3 = _axes3d(fig, 1, 2, 1)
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
    # d >= 3: slices along the third input, the others beyond the first two fixed at 0; for d > 3
    # the slicing input and the plane are the network's three most sensitive inputs (network_axes)
    (i, j), k = ((0, 1), 2) if d == 3 else network_axes(subject)
    vals = [0.5 * subject.lower[k], 0.0, 0.5 * subject.upper[k]]
    fig = _figure(12.0, 7.6)
    for col, val in enumerate(vals):
        fixed = np.zeros(d)
        fixed[k] = val
        GX, GY, X = _slice_grid(subject, (i, j), fixed)
        N = net.forward(X).reshape(GX.shape)
        ax = fig.add_subplot(2, 3, col + 1)
        pcm = ax.pcolormesh(GX, GY, N, shading="auto")
        levels = np.linspace(float(N.min()), float(N.max()), 9)[1:-1]
        if levels.size and levels[-1] > levels[0]:
            ax.contour(GX, GY, N, levels=levels, colors="k", linewidths=0.7)
            if have_model:
                T = _target(subject, X).reshape(GX.shape)
                ax.contour(GX, GY, T, levels=levels, colors="w", linewidths=0.9, linestyles="dashed")
        fig.colorbar(pcm, ax=ax, shrink=0.85, label="network output N")
        ax.set_title(f"network, {names[k]} = {val:.3g}")
        ax.set_xlabel(names[i])
        ax.set_ylabel(names[j])
        ax2 = fig.add_subplot(2, 3, col + 4)
        _draw_vtilde(ax2, subject, an, (i, j), fixed, with_model=have_model)
        ax2.set_title(f"V~ slice, {names[k]} = {val:.3g}")
    _save(fig, path)
    others = (f" in the plane ({names[i]}, {names[j]}), other inputs at 0 (the three inputs along which the network "
              "varies most over the workspace: mean |dN/dx_i| times the width of x_i)") if d > 3 else ""
    return (f"Slices at {names[k]} = {', '.join(f'{v:.3g}' for v in vals)}{others}. Top: the network output (colour, "
            "black level lines) against phi_u/u_scale (white dashed level lines at the same values). Bottom: the "
            "tightened set V~ = {|N| ≤ u_bar/u_scale − ε}, one colour per activation region (thin dashed: region "
            "boundaries; black dashed: the exact constraint |phi_u| = u_bar). Paper Fig. IllusAircraftCellEnum, "
            f"sliced for a {d}-input network.")


#: Sample points of the workspace for the network's sensitivity to each input (d > 3).
SENSITIVITY_SAMPLES = 512


def network_axes(subject: Subject) -> tuple[tuple[int, int], int]:
    """The plane ``(i, j)`` (i < j) and the slicing input ``k`` of the network figure for d > 3
    inputs: the three inputs with the largest sensitivity, mean over sampled points of the workspace
    of |dN/dx_i| (finite differences) times the width of x_i; ``k`` is the most sensitive, the plane
    the next two (ties by input order)."""
    net = subject.network
    assert net is not None
    d = net.n_inputs
    lo, hi = np.asarray(subject.lower, dtype=float), np.asarray(subject.upper, dtype=float)
    width = hi - lo
    X = lo + width * np.random.default_rng(0).uniform(size=(SENSITIVITY_SAMPLES, d))
    base = net.forward(X)
    sens = np.zeros(d)
    for a in range(d):
        h = 1e-6 * max(float(width[a]), 1e-12)
        Xh = X.copy()
        Xh[:, a] += h
        sens[a] = float(np.mean(np.abs(net.forward(Xh) - base))) / h * float(width[a])
    sens = np.array([float(f"{v:.9g}") for v in sens])
    order = sorted(range(d), key=lambda a: (-sens[a], a))
    i, j = sorted(order[1:3])
    return (i, j), order[0]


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
    axs = [_axes3d(fig, 1, 3, k + 1) for k in range(3)]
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
    titles = (f"Z_K: {len(an.zk)} pieces", f"boundary of Z_K: {nb} facet parts", f"E(P, {level:.6g}) ⊂ Z_K (zoom)")
    for k, (ax, t) in enumerate(zip(axs, titles)):
        a, b = (lo, hi) if k < 2 else (zlo, zhi)
        ax.set_xlim(a[0], b[0])
        ax.set_ylim(a[1], b[1])
        ax.set_zlim(a[2], b[2])
        ax.set_xlabel(names[0])
        ax.set_ylabel(names[1])
        ax.set_zlabel(names[2])
        ax.set_title(t)
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles: list[Any] = [Patch(facecolor=col, alpha=0.45, edgecolor="k", label=f"boundary: {kind}")
                          for kind, col in (_facet_kind("output"), _facet_kind("lower")) if kind in seen]
    handles.append(Patch(facecolor="#55A868", alpha=0.55, label=f"E(P, {level:.6g})"))
    if zstar is not None:
        handles.append(Line2D([], [], color="k", marker="*", linestyle="none", markersize=8,
                              label="touch point (level_upper)"))
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=8, frameon=False)
    _save(fig, path)
    return ("Left: Z_K = {z : (z, Kz) ∈ V~} in the flat coordinates, one colour per piece. Middle: its boundary "
            "(red: the network's tightened bound, blue: the workspace faces, as in the legend; facets shared by two "
            "pieces are not boundary). Right: the certified ellipsoid E(P, level) inside Z_K; the star is the point where the level "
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
def _from_boundary(tr: Any) -> str:
    return f"trajectories from the boundary of X_K\n(V_x = {tr.level:.6g})"


def _x_k_wireframe(ax: Any, model: Any, P: np.ndarray, level: float) -> None:
    """The boundary of X_K = phi_x(E(P, level)) as a wireframe (n = 3; nothing where phi_x is undefined)."""
    X, Y, Z = geo.ellipsoid_surface(P, level, res=24)
    pts = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)
    try:
        xs = np.asarray(model.phi_x(pts)).reshape(X.shape + (3,))
        ax.plot_wireframe(xs[..., 0], xs[..., 1], xs[..., 2], color="0.6", linewidth=0.3)
    except DomainError:
        pass


def _x_k_outline(ax: Any, model: Any, P: np.ndarray, level: float) -> bool:
    """The boundary of X_K = phi_x(E(P, level)) as a curve (n = 2); False where phi_x is undefined on it."""
    ell = geo.ellipse_outline(P, level, points=300)
    try:
        xe = np.asarray(model.phi_x(ell))
    except DomainError:
        return False
    ax.plot(xe[:, 0], xe[:, 1], color="0.4", linewidth=1.2, label="boundary of X_K")
    return True


def _decay_panel(ax: Any, tr: Any) -> None:
    """V_x(x(t)) / level along the trajectories against exp(-kappa t)."""
    ratio = tr.V / tr.level
    for k in range(ratio.shape[1]):
        ax.plot(tr.t, ratio[:, k], color=_color(k), linewidth=0.9)
    ax.plot(tr.t, np.exp(-tr.kappa * tr.t), "k--", linewidth=1.2, label="exp(−κ t)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("V_x(x(t)) / level")
    ax.set_ylim(0, 1.08)
    ax.legend(loc="upper right", fontsize=7)
    ax.set_title(f"decay at rate κ = {tr.kappa:g}")


def _input_panel(ax: Any, t: np.ndarray, u: np.ndarray, u_bar: float, name: str, title: str) -> None:
    """One input along the trajectories (u: T x N) relative to its bound, with the bounds +-1."""
    for k in range(u.shape[1]):
        ax.plot(t, u[:, k] / u_bar, color=_color(k), linewidth=0.9)
    for s in (1, -1):
        ax.axhline(s, color=BOUND_COLOR, linestyle=(0, (6, 3)), linewidth=1.1, zorder=1)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"{name}(t) / u_bar")
    ax.set_ylim(-1.15, 1.15)
    ax.set_title(title)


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
        ax = _axes3d(fig, 1, 3, 1)
        _x_k_wireframe(ax, model, P, tr.level)
        for k in range(tr.x.shape[1]):
            ax.plot(tr.x[:, k, 0], tr.x[:, k, 1], tr.x[:, k, 2], color=_color(k), linewidth=1.0)
            ax.scatter([tr.x[0, k, 0]], [tr.x[0, k, 1]], [tr.x[0, k, 2]], color=_color(k), s=10)
        ax.set_xlabel(sn[0])
        ax.set_ylabel(sn[1])
        ax.set_zlabel(sn[2])
    elif n == 2:
        ax = fig.add_subplot(1, 3, 1)
        _x_k_outline(ax, model, P, tr.level)
        for k in range(tr.x.shape[1]):
            ax.plot(tr.x[:, k, 0], tr.x[:, k, 1], color=_color(k), linewidth=1.0)
            ax.plot(tr.x[0, k, 0], tr.x[0, k, 1], "o", color=_color(k), markersize=3)
        ax.set_xlabel(sn[0])
        ax.set_ylabel(sn[1])
        ax.legend(loc="best", fontsize=7)
    else:  # n > 3: the two states spreading most
        ax = _trajectory_panel(fig, 1, 3, 1, subject, tr)
    if n <= 3:
        ax.set_title(_from_boundary(tr))
    _decay_panel(fig.add_subplot(1, 3, 2), tr)
    _input_panel(fig.add_subplot(1, 3, 3), tr.t, tr.u, subject.u_bar, model.input_name,
                 "input μ_K(x(t)) against |u| ≤ u_bar")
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


#: Workspace panels are drawn this fraction of the box's width beyond it on each side, so that a
#: marker on the boundary (the witness often is on a corner) is drawn whole.
PANEL_PAD = 0.04


def _padded_limits(ax: Any, subject: Subject, axes: tuple[int, int]) -> None:
    """Limits of a panel over the workspace in the inputs ``axes``, padded by :data:`PANEL_PAD`."""
    for k, setter in zip(axes, (ax.set_xlim, ax.set_ylim)):
        lo, hi = float(subject.lower[k]), float(subject.upper[k])
        pad = PANEL_PAD * (hi - lo)
        setter(lo - pad, hi + pad)


def _integer_axis(axis: Any) -> None:
    """Ticks at integers only (depths, counts on a linear axis)."""
    from matplotlib.ticker import MaxNLocator

    axis.set_major_locator(MaxNLocator(integer=True, min_n_ticks=1))  # one tick, not fractions, on a narrow view


def count_ticks(vmin: float, vmax: float) -> list[float]:
    """Ticks of a logarithmic count axis over ``[vmin, vmax]``: the counts 1, 2, 5, 10, 20, 50, ...
    inside it, or, where fewer than three of those fall inside (less than a decade), the integers
    inside it (all of them up to five, else those a linear integer locator picks); integers
    either way, and none when no integer lies inside.

    Parameters
    ----------
    vmin, vmax : float
        The axis' view interval (either order).

    Returns
    -------
    list of float
        The tick values, increasing.
    """
    from matplotlib.ticker import MaxNLocator

    lo, hi = sorted((float(vmin), float(vmax)))
    lo, hi = max(lo, 1.0), max(hi, 1.0)
    top = math.ceil(math.log10(hi)) + 1
    ticks = [float(m * 10 ** e) for e in range(top + 1) for m in (1, 2, 5) if lo <= m * 10 ** e <= hi]
    if len(ticks) >= 3:
        return ticks
    ints = range(math.ceil(lo), math.floor(hi) + 1)
    if len(ints) <= 5:
        return [float(v) for v in ints]
    return [float(v) for v in MaxNLocator(nbins=4, integer=True).tick_values(lo, hi)
            if lo <= v <= hi and float(v).is_integer()]


def _count_axis(axis: Any) -> None:
    """A logarithmic count axis with integer ticks (:func:`count_ticks`) labelled as plain numbers
    instead of powers of ten; minor ticks unlabelled."""
    from matplotlib.ticker import FuncFormatter, Locator, NullFormatter

    class _Counts(Locator):  # type: ignore[misc]
        def __call__(self) -> list[float]:
            assert self.axis is not None  # set by set_major_locator
            return self.tick_values(*self.axis.get_view_interval())

        def tick_values(self, vmin: float, vmax: float) -> list[float]:
            return count_ticks(vmin, vmax)

    axis.set_major_locator(_Counts())
    axis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:,.0f}"))
    axis.set_minor_formatter(NullFormatter())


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
    _integer_axis(ax1.xaxis)
    _count_axis(ax1.yaxis)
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
        _count_axis(fig.colorbar(pcm, ax=ax2, shrink=0.85, label="leaf boxes per cell").ax.yaxis)
        if wl is not None:
            wlo, whi = np.asarray(wl["lower"], dtype=float), np.asarray(wl["upper"], dtype=float)
            ax2.add_patch(Rectangle((wlo[i], wlo[j]), whi[i] - wlo[i], whi[j] - wlo[j], fill=False, edgecolor="r",
                                    linewidth=1.5))
            ax2.plot(0.5 * (wlo[i] + whi[i]), 0.5 * (wlo[j] + whi[j]), "o", markersize=9, markerfacecolor="none",
                     markeredgecolor="r", markeredgewidth=1.5, label="worst leaf", clip_on=False, zorder=5)
        if wit is not None:
            ax2.plot(wit[i], wit[j], "r*", markersize=11, label="witness", clip_on=False, zorder=6)
        _padded_limits(ax2, subject, (i, j))
        ax2.set_xlabel(names[i])
        ax2.set_ylabel(names[j])
        ax2.legend(loc="best", fontsize=7)  # "best" keeps clear of the markers (the witness is often on a corner)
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
            _padded_limits(ax3, subject, (i, j))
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


def _ratio_text(subject: Subject, an: Analysis) -> str:
    """The tightness ratio as the captions show it."""
    ratio = tightness(subject, an)
    return f"{ratio:.4f}" if ratio is not None else "n/a"


def _tightness_directions(subject: Subject, P: np.ndarray,
                          ray: Any) -> tuple[list[tuple[str, np.ndarray]], float, np.ndarray]:
    """The directions d (d'Pd = 1) of the tightness figures, (label, d): towards the level's witness
    and towards the ray-cast limit; and the levels c drawn, 0 to 1.25 x the larger of the two."""
    assert subject.level is not None
    dirs = []
    zstar = _touch_point(subject)
    if zstar is not None and float(zstar @ P @ zstar) > 0:
        dirs.append(("direction of the level's witness z*", zstar / math.sqrt(float(zstar @ P @ zstar))))
    rp = np.asarray(ray.point)
    if float(rp @ P @ rp) > 0:
        dirs.append(("direction of the ray-cast limit", rp / math.sqrt(float(rp @ P @ rp))))
    cmax = 1.25 * max(ray.limit, subject.level)
    return dirs, cmax, np.linspace(0.0, cmax, 400)


@_figure_doc
def fig_tightness(subject: Subject, an: Analysis, path: Path) -> str:
    """Draw the certified level against the exact-constraint limit found by ray casting."""
    if an.ray is None or subject.gain is None or subject.level is None or subject.model is None:
        raise Skip(an.skipped.get("ray", "no gain or no system"))
    P = np.asarray(subject.gain.P)
    ray = an.ray
    dirs, cmax, cs = _tightness_directions(subject, P, ray)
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
    rs = _ratio_text(subject, an)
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
def _gains_to_draw(subject: Subject, an: Analysis) -> tuple[list[Any], int]:
    """The gains of the PI-set comparison and n (:class:`Skip` without them)."""
    gl = an.multigains
    if not gl or subject.gain is None:
        raise Skip(an.skipped.get("multigains", "no gain"))
    return gl, subject.gain.n


def _gain_ellipses(ax: Any, gl: Sequence[Any], n: int, axes: tuple[int, int], *, labels: bool) -> None:
    """E(P, level) of every gain with a positive level (n = 2: whole; else projected on ``axes``),
    solid where certified; ``labels``: name each in the legend, with its volume."""
    for k, g in enumerate(gl):
        if g.level is None or g.level <= 0:
            continue
        ell = geo.ellipse_outline(g.P, g.level) if n == 2 else geo.ellipsoid_projection(g.P, g.level, axes)
        vol = f", Vol = {g.volume:.4g}" if g.volume is not None else ""
        ax.plot(ell[:, 0], ell[:, 1], "-" if g.certified else "--", color=_color(k),
                linewidth=1.6 if g.certified else 1.1, label=f"{g.label}{vol}" if labels else None)


@_figure_doc
def fig_multigains(subject: Subject, an: Analysis, path: Path) -> str:
    """Draw the certified ellipsoids of several gain presets in one plot."""
    gl, n = _gains_to_draw(subject, an)
    if n == 2:
        pairs: Sequence[tuple[int, int]] = [(0, 1)]
    elif n == 3:
        pairs = [(0, 1), (0, 2), (1, 2)]
    else:  # the planes of the projection figure
        pairs = plane_choice(subject)["projections"]
    fig = _figure(4.6 * len(pairs), 4.2)
    for p_i, (a, b) in enumerate(pairs):
        ax = fig.add_subplot(1, len(pairs), p_i + 1)
        _gain_ellipses(ax, gl, n, (a, b), labels=p_i == 0)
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
#: Line styles and markers of the controllers in :func:`fig_controllers` (one per controller, in
#: name order), so that no run hides another where their curves coincide.
CONTROLLER_STYLES: tuple[tuple[Any, str], ...] = (("-", "o"), ("--", "s"), ("-.", "^"), (":", "D"),
                                                   ((0, (5, 1, 1, 1)), "v"), ((0, (1, 1)), "P"))


def _uses_certificate(run: Mapping[str, Any]) -> bool:
    """Whether a simulation run's controller relies on a certificate the kernel found verified
    (``settings.certificate.status``, written by ``verify simulate``)."""
    settings = run.get("settings")
    cert = settings.get("certificate") if isinstance(settings, Mapping) else None
    return isinstance(cert, Mapping) and cert.get("status") == "verified"


def axis_label(name: str) -> str:
    """The axis label of a model's state or input ``name``: the name and its unit.

    Model files (``model.toml``) declare no units, so the unit is written as "model units" (the
    units the model's parameters and ``u_bar`` are given in).

    Parameters
    ----------
    name : str
        A state or input name of the model.

    Returns
    -------
    str
        ``"name [model units]"``.
    """
    return f"{name} [model units]"


@_figure_doc
def fig_controllers(subject: Subject, an: Analysis, path: Path) -> str:
    """Draw the simulated closed-loop runs of the controllers (states and input) from the simulations file."""
    from matplotlib.lines import Line2D

    sims = an.simulations
    if not sims:
        raise Skip("no simulations file")
    runs = [r for r in sims["runs"] if r.get("applicable", True) is not False and r.get("t") and r.get("x")]
    if not runs:
        raise Skip("no applicable simulation run with a trajectory")
    cases = sorted({str(r.get("case", "?")) for r in runs})
    ctrls = sorted({str(r["controller"]) for r in runs})
    certified = {str(r["controller"]) for r in runs if _uses_certificate(r)}
    # the runs on a certificate are drawn last (on top), each controller in its own colour, line style and marker
    runs = sorted(runs, key=lambda r: (str(r["controller"]) in certified, ctrls.index(str(r["controller"]))))
    state = subject.model.state_names[0] if subject.model is not None else "x1"
    inp = subject.model.input_name if subject.model is not None else "u"
    fig = _figure(11.0, 3.4 * len(cases) + 0.6)
    for ci, case in enumerate(cases):
        ax1 = fig.add_subplot(len(cases), 2, 2 * ci + 1)
        ax2 = fig.add_subplot(len(cases), 2, 2 * ci + 2)
        for r in runs:
            if str(r.get("case", "?")) != case:
                continue
            c = ctrls.index(str(r["controller"]))
            ls, mk = CONTROLLER_STYLES[c % len(CONTROLLER_STYLES)]
            z = 3 if str(r["controller"]) in certified else 2
            t = np.asarray(r["t"], dtype=float)
            x = np.asarray(r["x"], dtype=float)
            every = max(1, len(t) // 12)
            kw = {"color": _color(c), "linestyle": ls, "linewidth": 1.4, "alpha": 0.9, "zorder": z}
            ax1.plot(t[: len(x)], x[: len(t), 0], marker=mk, markevery=(c * every // max(len(ctrls), 1), every),
                     markersize=4, **kw)
            if r.get("u") is not None:
                u = np.asarray(r["u"], dtype=float)
                ax2.step(t[: len(u)], u[: len(t)], where="post", **kw)
                ax2.plot(t[: len(u)], u[: len(t)], linestyle="none", marker=mk, markersize=4, color=_color(c),
                         markevery=(c * every // max(len(ctrls), 1), every), alpha=0.9, zorder=z)
        for s_ in (1, -1):
            ax2.axhline(s_ * subject.u_bar, color=BOUND_COLOR, linestyle=(0, (6, 3)), linewidth=1.1, zorder=1)
        ax1.set_title(f"case {case}: {state}(t)")
        ax2.set_title(f"case {case}: {inp}(t) against ±u_bar")
        for ax in (ax1, ax2):
            ax.set_xlabel("t [s]")
        ax1.set_ylabel(axis_label(state))
        ax2.set_ylabel(axis_label(inp))
    handles = []
    for c, name in enumerate(ctrls):
        ls, mk = CONTROLLER_STYLES[c % len(CONTROLLER_STYLES)]
        handles.append(Line2D([], [], color=_color(c), linestyle=ls, marker=mk, markersize=4,
                              label=name + (" (verified certificate)" if name in certified else "")))
    handles.append(Line2D([], [], color=BOUND_COLOR, linestyle=(0, (6, 3)), linewidth=1.1,
                          label=f"input bound ±u_bar = ±{subject.u_bar:g}"))
    fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 3), fontsize=8, frameon=False)
    _save(fig, path)
    return (f"Closed-loop simulations of the controllers (from the simulations file): the first state {state} and "
            f"the applied input {inp} against the bound ±u_bar (dark dashed lines), one colour, line style and marker "
            "per controller; the controllers that rely on a verified certificate are drawn on top. Paper Fig. "
            "CompareControllers.")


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
    if n > 3:  # the slice planes through the witness (plane_choice)
        planes = geo.slice_pairs(P, level, zstar, MAX_PLANES)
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
    _integer_axis(ax1.xaxis)
    _integer_axis(ax1.yaxis)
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
        _count_axis(fig.colorbar(pcm, ax=ax2, shrink=0.85, label="inside leaves per cell").ax.yaxis)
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


# ------------------------------------------------------------------------------------------------
# Slices and projections of E(P, level) for n > 3 and for m inputs (issue 13)
# ------------------------------------------------------------------------------------------------
#: At most this many slices, and this many projections, of E(P, level) are drawn.
MAX_PLANES = 3
#: Grid points per axis on which every constraint is evaluated in a slice plane.
PLANE_GRID = 201
#: Half-width of a slice panel, and of a projection panel, in units of the ellipsoid's extent.
SLICE_VIEW = 1.6
PROJECTION_VIEW = 1.3
#: Boundary points of E(P, level) sampled for each constraint's least margin (projections).
BOUNDARY_SAMPLES = 20000


def _flat_labels(subject: Subject) -> list[str]:
    assert subject.gain is not None
    if subject.model is not None:
        return list(subject.model.flat_names)
    return [f"z{i + 1}" for i in range(subject.gain.n)]


def constraint_views(subject: Subject) -> list[tuple[str, Subject]]:
    """(input name, single-input subject) of every network constraint |N_j(Tz)| <= beta_j: one
    per input of a format-3 certificate, the certificate itself for format 2, none for a direct one."""
    if subject.multi:
        return [(c.name, c.subject) for c in subject.constraints]
    if subject.network is None or subject.bound is None:
        return []
    return [(subject.model.input_name if subject.model is not None else "u", subject)]


def _planes_skip(subject: Subject, an: Analysis) -> str | None:
    """Why the slices and projections of E(P, level) are not drawn (None: they are)."""
    if subject.gain is None or not subject.level or subject.level <= 0:
        return "no gain or no positive level"
    if not constraint_views(subject):
        return "no network constraint (direct certificate)" if subject.direct else "no network constraint"
    if not subject.multi and subject.gain.n <= 3:
        return "n <= 3: Z_K is drawn whole (figures zk and zk_slices)"
    if subject.gain.n < 2:
        return "n = 1: E(P, level) is an interval (see the tightness figure)"
    return None


def _constraint_fields(subject: Subject, Z: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
    """At rows Z (N x n): |N_j(Tz)| - beta_j for every constraint (> 0: violated) and the
    workspace excess max_i max(lower_i - (Tz)_i, (Tz)_i - upper_i) / width_i (> 0: outside)."""
    from verify.regions import flat_to_input_map

    assert subject.gain is not None
    views = constraint_views(subject)
    net0 = views[0][1].network
    assert net0 is not None
    X = Z @ flat_to_input_map(net0.inputs, subject.gain.K_matrix).T
    fields = []
    for _, cs in views:
        assert cs.network is not None and cs.bound is not None
        fields.append(np.abs(cs.network.forward(X)) - cs.bound)
    lo, hi = views[0][1].lower, views[0][1].upper
    width = np.where(hi > lo, hi - lo, 1.0)
    W = np.max(np.maximum(lo - X, X - hi) / width, axis=1)
    return fields, W


def _fill_violation(ax: Any, GX: np.ndarray, GY: np.ndarray, G: np.ndarray, color: str, *, dashed: bool = False,
                    alpha: float = 0.22) -> bool:
    """Shade {G > 0} and draw {G = 0} on a grid; False when G <= 0 on the whole grid."""
    if not (G > 0).any():
        return False
    top = float(np.nanmax(G))
    ax.contourf(GX, GY, G, levels=[0.0, top + 1.0], colors=[color], alpha=alpha)
    if (G < 0).any():
        ax.contour(GX, GY, G, levels=[0.0], colors=[color], linewidths=1.0 if dashed else 1.4,
                   linestyles="dashed" if dashed else "solid")
    return True


def _plane_legend(fig: Any, subject: Subject, *, extra: Sequence[Any] = (), regions: bool = True) -> None:
    """One legend below the panels: the constraints' shaded regions (``regions``), ``extra``, the witness."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles: list[Any] = []
    if regions:
        for j, (name, cs) in enumerate(constraint_views(subject)):
            handles.append(Patch(facecolor=_color(j), alpha=0.45, edgecolor=_color(j),
                                 label=f"{name}: |N(Tz)| > β = {cs.bound:.4g}"))
        handles.append(Patch(facecolor="0.55", alpha=0.35, edgecolor="0.35", linestyle="--",
                             label="outside the workspace"))
    handles.extend(extra)
    handles.append(Line2D([], [], color="k", marker="*", linestyle="none", markersize=9, label="witness z* (level_upper)"))
    fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 3), fontsize=8, frameon=False)


def _plane_grid(through: np.ndarray, axes: tuple[int, int], half: np.ndarray,
                res: int = PLANE_GRID) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    a, b = axes
    xs = np.linspace(-half[a], half[a], res)
    ys = np.linspace(-half[b], half[b], res)
    GX, GY = np.meshgrid(xs, ys)
    Z = np.tile(through, (GX.size, 1))
    Z[:, a] = GX.ravel()
    Z[:, b] = GY.ravel()
    return GX, GY, Z


def _values(names: Sequence[str], z: np.ndarray, skip: Sequence[int] = ()) -> str:
    return ", ".join(f"{names[k]} = {z[k]:.4g}" for k in range(len(z)) if k not in skip)


def plane_choice(subject: Subject) -> dict[str, Any]:
    """The planes the report draws for E(P, level): ``{"slices": [(a, b), ...], "projections":
    [...], "through": z*}`` (0-based coordinate pairs, a < b, in rank order).

    The rule (see the module docstring): slices through the witness z* = ``level_upper.point`` in
    the planes holding most of the normal P z* of E(P, level) at z*
    (:func:`verify.report.geometry.slice_pairs`), projections on the planes of the coordinates
    along which the witness lies (:func:`~verify.report.geometry.projection_pairs`); at most
    :data:`MAX_PLANES` of each, all pairs for n = 3, the one plane for n = 2 (no projection: E is
    drawn whole); without a witness, the largest extents and the origin."""
    assert subject.gain is not None
    P = np.asarray(subject.gain.P)
    n = P.shape[0]
    level = float(subject.level or 0.0)
    zstar = _touch_point(subject)
    if zstar is not None and zstar.shape != (n,):
        zstar = None
    if n == 2:
        return {"slices": [(0, 1)], "projections": [], "through": zstar if zstar is not None else np.zeros(2)}
    return {"slices": geo.slice_pairs(P, level, zstar, MAX_PLANES),
            "projections": geo.projection_pairs(P, level, zstar, MAX_PLANES),
            "through": zstar if zstar is not None else np.zeros(n)}


def _binding_text(subject: Subject, an: Analysis) -> str:
    w = an.witness
    if w is None or not subject.multi:
        return ""
    if w.binding is None:
        return f" At z* the workspace face {w.face} binds."
    c = subject.constraints[w.binding]
    return (f" At z* input {c.name} binds: |N(Tz*)| = {w.network[w.binding]:.10g} against β = {c.bound:.10g}"
            + "".join(f"; {o.name}: margin {w.margin[o.index]:.3g}" for o in subject.constraints if o.index != w.binding)
            + ".")


class _Planes(NamedTuple):
    """What the slice and projection figures of E(P, level) share (:func:`_planes`)."""

    P: np.ndarray
    n: int
    level: float
    names: list[str]
    choice: dict[str, Any]
    through: np.ndarray
    zstar: np.ndarray | None
    half: np.ndarray  # the panels' half-widths


def _planes(subject: Subject, an: Analysis, view: float, *, skip_plane: str | None = None) -> _Planes:
    """The common data of the slice and projection figures, ``half`` = ``view`` x the ellipsoid's
    extent. Raises :class:`Skip` where the planes are not drawn, and with ``skip_plane`` for n = 2."""
    why = _planes_skip(subject, an)
    if why:
        raise Skip(why)
    assert subject.gain is not None
    P = np.asarray(subject.gain.P)
    n = P.shape[0]
    if n == 2 and skip_plane:
        raise Skip(skip_plane)
    level = float(subject.level or 0.0)
    choice = plane_choice(subject)
    return _Planes(P, n, level, _flat_labels(subject), choice, np.asarray(choice["through"], dtype=float),
                   _touch_point(subject), view * geo.ellipsoid_extent(P, level))


def _plane_frame(ax: Any, axes: tuple[int, int], zstar: np.ndarray | None, half: np.ndarray,
                 names: Sequence[str]) -> None:
    """The witness z* (a star) and the limits and labels of a panel in the plane of ``axes``."""
    a, b = axes
    if zstar is not None:
        ax.plot(zstar[a], zstar[b], "k*", markersize=10, clip_on=False, zorder=6)
    ax.set_xlim(-half[a], half[a])
    ax.set_ylim(-half[b], half[b])
    ax.set_xlabel(names[a])
    ax.set_ylabel(names[b])


@_figure_doc
def fig_level_slices(subject: Subject, an: Analysis, path: Path) -> str:
    """Draw slices through the level's witness z*: every constraint's admissible region and the section of E(P, level)."""
    P, n, level, names, choice, through, zstar, half = _planes(subject, an, SLICE_VIEW)
    pairs = choice["slices"]
    fig = _figure(max(4.4 * len(pairs), 6.4), 4.9)
    for p_i, (a, b) in enumerate(pairs):
        ax = fig.add_subplot(1, len(pairs), p_i + 1)
        GX, GY, Z = _plane_grid(through, (a, b), half)
        fields, W = _constraint_fields(subject, Z)
        for j, G in enumerate(fields):
            _fill_violation(ax, GX, GY, G.reshape(GX.shape), _color(j))
        _fill_violation(ax, GX, GY, W.reshape(GX.shape), "0.55", dashed=True, alpha=0.3)
        ell = geo.ellipsoid_slice(P, level, (a, b), through) if n > 2 else geo.ellipse_outline(P, level)
        if len(ell):
            ax.fill(ell[:, 0], ell[:, 1], color="#55A868", alpha=0.35)
            ax.plot(ell[:, 0], ell[:, 1], color="#2F6B3A", linewidth=1.5)
        _plane_frame(ax, (a, b), zstar, half, names)
        ax.set_title(f"slice ({names[a]}, {names[b]}) through z*" if n > 2 else f"the ({names[a]}, {names[b]}) plane")
    from matplotlib.patches import Patch

    _plane_legend(fig, subject, extra=[Patch(facecolor="#55A868", alpha=0.35, edgecolor="#2F6B3A",
                                             label=f"E(P, {level:.6g}) in the plane")])
    _save(fig, path)
    where = "the witness z* of the level (level_upper.point)" if zstar is not None else "the origin (no witness recorded)"
    fixed = ("; the other coordinates at z*: " + "; ".join(
        f"panel {k + 1}: {_values(names, through, (a, b))}" for k, (a, b) in enumerate(pairs))) if n > 2 else ""
    rule = ("" if n == 2 else " The planes are the coordinate pairs holding most of the ellipsoid's normal P z* at the "
            "witness, in units of the ellipsoid's extent along each axis (the planes in which E(P, level) meets the "
            "binding constraint across the widest section).")
    return (f"E(P, level) (green) and every constraint of the certificate in the plane{'s' if n > 2 else ''} through "
            f"{where}{fixed}. Shaded in each input's colour: where its tightened network bound |N_j(Tz)| ≤ "
            "β_j = u_bar_j/u_scale_j − ε_j fails (evaluated on a grid in the plane, v = Kz); grey, dashed: outside the "
            f"workspace. A constraint without a shaded part holds on the whole panel.{rule}"
            + _binding_text(subject, an))


@_figure_doc
def fig_level_projections(subject: Subject, an: Analysis, path: Path) -> str:
    """Draw projections of E(P, level) on coordinate pairs, with the witness and each constraint's least margin."""
    P, _, level, names, choice, through, zstar, half = _planes(
        subject, an, PROJECTION_VIEW, skip_plane="n = 2: E(P, level) is drawn whole in the slice figure")
    views = constraint_views(subject)
    # each constraint's least margin beta_j - |N_j(Tz)| over sampled boundary points of E(P, level)
    from verify.level.invariance import sample_ellipsoid

    Zb, _ = sample_ellipsoid(P, level, BOUNDARY_SAMPLES, boundary_fraction=1.0, rng=np.random.default_rng(0))
    fields, _W = _constraint_fields(subject, Zb)
    least = [(int(np.argmax(G)), float(-np.max(G))) for G in fields]
    ws_rows = {}
    net0 = views[0][1].network
    assert net0 is not None
    for r_, nm in enumerate(net0.inputs):
        if nm in names:
            ws_rows[names.index(nm)] = (views[0][1].lower[r_], views[0][1].upper[r_])
    pairs = choice["projections"]
    fig = _figure(max(4.4 * len(pairs), 6.4), 4.9)
    drawn_ws = False
    for p_i, (a, b) in enumerate(pairs):
        ax = fig.add_subplot(1, len(pairs), p_i + 1)
        shadow = geo.ellipsoid_projection(P, level, (a, b))
        ax.fill(shadow[:, 0], shadow[:, 1], color="#55A868", alpha=0.3)
        ax.plot(shadow[:, 0], shadow[:, 1], color="#2F6B3A", linewidth=1.5)
        sec = geo.ellipsoid_slice(P, level, (a, b), through)
        if len(sec):
            ax.plot(sec[:, 0], sec[:, 1], color="#2F6B3A", linewidth=1.0, linestyle="--")
        for axis, k in ((0, a), (1, b)):
            if k in ws_rows:
                for v in ws_rows[k]:
                    if -half[k] <= v <= half[k]:
                        (ax.axvline if axis == 0 else ax.axhline)(v, color="0.35", linestyle="--", linewidth=1.0)
                        drawn_ws = True
        for j, (idx, _m) in enumerate(least):
            ax.plot(Zb[idx, a], Zb[idx, b], "o", color=_color(j), markersize=7, markeredgecolor="k", zorder=5)
        _plane_frame(ax, (a, b), zstar, half, names)
        ax.set_title(f"projection on ({names[a]}, {names[b]})")
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    extra = [Patch(facecolor="#55A868", alpha=0.3, edgecolor="#2F6B3A", label=f"projection of E(P, {level:.6g})"),
             Line2D([], [], color="#2F6B3A", linestyle="--", label="its section through z*")]
    extra += [Line2D([], [], color=_color(j), marker="o", markeredgecolor="k", linestyle="none",
                     label=f"{name}: least margin β − |N| = {m:.3g} on ∂E") for j, ((name, _), (_i, m)) in enumerate(zip(views, least))]
    if drawn_ws:
        extra.append(Line2D([], [], color="0.35", linestyle="--", label="workspace bound"))
    _plane_legend(fig, subject, extra=extra, regions=False)
    _save(fig, path)
    return ("Projections (shadows) of E(P, level) on coordinate pairs (green; dashed: its section through the witness "
            "z*), the witness (star) and, per input, the point of the ellipsoid's boundary where the tightened network "
            f"bound comes closest (least β_j − |N_j(Tz)| over {BOUNDARY_SAMPLES} sampled boundary points; dots in the "
            "input's colour, the margin in the legend). Dashed grey lines: workspace bounds of a plotted coordinate. "
            "The planes are the coordinate pairs along which the witness lies, relative to the ellipsoid's extent "
            "(|z*_i| / r_i, r_i the half-extent of E along z_i)." + _binding_text(subject, an))


def _trajectory_panel(fig: Any, rows: int, cols: int, index: int, subject: Subject, tr: Any) -> Any:
    """The first panel of the invariance figure: the trajectories in the original coordinates
    (phase plane for n = 2, 3-D for n = 3, the two states spreading most for n > 3)."""
    assert subject.model is not None and subject.gain is not None
    model = subject.model
    n = model.n
    P = np.asarray(subject.gain.P)
    sn = model.state_names
    if n == 3:
        ax = _axes3d(fig, rows, cols, index)
        _x_k_wireframe(ax, model, P, tr.level)
        for k in range(tr.x.shape[1]):
            ax.plot(tr.x[:, k, 0], tr.x[:, k, 1], tr.x[:, k, 2], color=_color(k), linewidth=1.0)
        ax.set_xlabel(sn[0])
        ax.set_ylabel(sn[1])
        ax.set_zlabel(sn[2])
        ax.set_title(_from_boundary(tr))
        return ax
    ax = fig.add_subplot(rows, cols, index)
    if n == 1:
        for k in range(tr.x.shape[1]):
            ax.plot(tr.t, tr.x[:, k, 0], color=_color(k), linewidth=1.0)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(sn[0])
        ax.set_title(_from_boundary(tr))
        return ax
    if n == 2:
        a, b = 0, 1
        if _x_k_outline(ax, model, P, tr.level):
            ax.legend(loc="best", fontsize=7)
        title = _from_boundary(tr)
    else:
        spread = tr.x.reshape(-1, n).std(axis=0)
        a, b = sorted(int(k) for k in np.argsort(-spread, kind="stable")[:2])
        title = f"trajectories ({sn[a]}, {sn[b]}: the widest spread)\nfrom the boundary of X_K"
    for k in range(tr.x.shape[1]):
        ax.plot(tr.x[:, k, a], tr.x[:, k, b], color=_color(k), linewidth=1.0)
        ax.plot(tr.x[0, k, a], tr.x[0, k, b], "o", color=_color(k), markersize=3)
    ax.set_xlabel(sn[a])
    ax.set_ylabel(sn[b])
    ax.set_title(title)
    return ax


@_figure_doc
def fig_invariance_multi(subject: Subject, an: Analysis, path: Path) -> str:
    """Draw closed-loop trajectories with m inputs: the states, V along them and every input against its bound."""
    tr = an.trajectories
    if tr is None or subject.model is None or subject.gain is None:
        raise Skip(an.skipped.get("trajectories", "no gain or no system"))
    U = tr.u if tr.u.ndim == 3 else tr.u[:, :, None]
    m = U.shape[2]
    panels = 2 + m
    cols = 3 if panels in (3, 5, 6) or panels > 6 else 2
    rows = -(-panels // cols)
    fig = _figure(4.4 * cols, 3.6 * rows)
    _trajectory_panel(fig, rows, cols, 1, subject, tr)
    _decay_panel(fig.add_subplot(rows, cols, 2), tr)
    names = [c.name for c in subject.constraints] if subject.multi else [subject.model.input_name]
    bars = [c.subject.u_bar for c in subject.constraints] if subject.multi else [subject.u_bar]
    for j in range(m):
        _input_panel(fig.add_subplot(rows, cols, 3 + j), tr.t, U[:, :, j], bars[j], names[j],
                     f"input {names[j]} against |{names[j]}| ≤ {bars[j]:g}")
    _save(fig, path)
    return (f"{tr.x.shape[1]} trajectories of the true nonlinear closed loop x' = f(x) + g(x) μ_K(x) (every input "
            "u_j = phi_u_j(z, Kz)) from states on the boundary of X_K = {x : V_x(x) ≤ level}, in the original "
            "coordinates (first panel); V_x decays at least like exp(−κ t) and every input stays within its bound. "
            "A simulation: evidence, not proof. Paper Fig. InvarianceTest.")


@_figure_doc
def fig_tightness_multi(subject: Subject, an: Analysis, path: Path) -> str:
    """Draw the certified level against the exact-constraint limit of every input (ray casting)."""
    from verify.regions import flat_to_input_map

    if an.ray is None or subject.gain is None or subject.level is None or subject.model is None:
        raise Skip(an.skipped.get("ray", "no gain or no system"))
    P = np.asarray(subject.gain.P)
    K = np.asarray(subject.gain.K_matrix)
    ray = an.ray
    dirs, cmax, cs = _tightness_directions(subject, P, ray)
    fig = _figure(max(5.2 * len(dirs), 6.4), 4.4)
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles: list[Any] = []
    exits = False
    for k, (label, dvec) in enumerate(dirs):
        ax = fig.add_subplot(1, len(dirs), k + 1)
        Z = np.sqrt(cs)[:, None] * dvec[None, :]
        inside = np.ones(len(Z), dtype=bool)
        for j, c in enumerate(subject.constraints):
            v = c.subject
            assert v.model is not None and v.network is not None and v.epsilon is not None
            try:
                u = np.asarray(v.model.phi_u(Z, Z @ K.T), dtype=float)
            except DomainError:
                u = np.full(len(Z), np.nan)
            T = flat_to_input_map(v.network.inputs, K)
            Xin = Z @ T.T
            netb = (np.abs(v.network.forward(Xin)) + v.epsilon) / (v.u_bar / v.u_scale)
            inside &= np.all((Xin >= v.lower - 1e-12) & (Xin <= v.upper + 1e-12), axis=1)
            ax.plot(cs, np.abs(u) / v.u_bar, color=_color(j))
            ax.plot(cs, netb, color=_color(j), linestyle="--")
        if (~inside).any():
            ax.axvspan(cs[np.argmax(~inside)], cmax, color="0.85")
            exits = True
        ax.axhline(1.0, color="0.3", linestyle=":", linewidth=1.0)
        ax.axvline(subject.level, color="#55A868", linewidth=1.5)
        ax.axvline(ray.limit, color="k", linestyle=":", linewidth=1.4)
        ax.set_xlabel("level c (z = sqrt(c) d, d'Pd = 1)")
        ax.set_ylabel("constraint value (1 = bound)")
        ax.set_xlim(0, cmax)
        ax.set_title(label)
    for j, c in enumerate(subject.constraints):
        handles.append(Line2D([], [], color=_color(j), label=f"{c.name}: |phi_u(z, Kz)| / u_bar (exact)"))
        handles.append(Line2D([], [], color=_color(j), linestyle="--", label=f"{c.name}: (|N| + ε) / (u_bar/u_scale)"))
    handles += [Patch(color="0.85", label="outside the workspace")] if exits else []
    handles += [Line2D([], [], color="#55A868", linewidth=1.5, label=f"certified level {subject.level:.6g}"),
                Line2D([], [], color="k", linestyle=":", linewidth=1.4, label=f"ray-cast limit {ray.limit:.6g}")]
    fig.legend(handles=handles, loc="outside lower center", ncols=2, fontsize=8, frameon=False)
    _save(fig, path)
    rs = _ratio_text(subject, an)
    return (f"Tightness ratio level / exact-constraint limit = {rs}. Along two directions of the P-sphere, for every "
            "input in its colour: the exact constraint |phi_u_j(z, Kz)| / u_bar_j (solid) against the certified network "
            "bound (|N_j| + ε_j) / (u_bar_j/u_scale_j) (dashed); 1 is the bound. The certified level (green) is where "
            "the first of the network bounds or the workspace binds; the ray-cast limit (black dotted) is an upper "
            "estimate of where the first exact constraint binds, so the ratio is a lower estimate of the true tightness.")


@_figure_doc
def fig_multigains_multi(subject: Subject, an: Analysis, path: Path) -> str:
    """Draw the certified ellipsoids of several LMI gains (m inputs) in the projection planes."""
    gl, n = _gains_to_draw(subject, an)
    if n < 2:
        raise Skip("n = 1: the PI sets are intervals")
    names = _flat_labels(subject)
    pairs: Sequence[tuple[int, int]] = [(0, 1)] if n == 2 else plane_choice(subject)["projections"]
    fig = _figure(max(4.6 * len(pairs), 6.4), 4.6)
    for p_i, (a, b) in enumerate(pairs):
        ax = fig.add_subplot(1, len(pairs), p_i + 1)
        _gain_ellipses(ax, gl, n, (a, b), labels=p_i == 0)
        ax.set_xlabel(names[a])
        ax.set_ylabel(names[b])
        ax.set_title("E(P, level)" if n == 2 else f"E(P, level) projected on ({names[a]}, {names[b]})")
    fig.legend(loc="outside lower center", ncols=2, fontsize=8, frameon=False)
    _save(fig, path)
    return ("PI sets E(P, level) for LMI gains of the block form (eq:LMIGainPara, max log det) with several decay rates "
            "κ, with their volumes; each level is the least over the inputs of the per-region QP level of network j with "
            "ε_j (dashed: floating point, not certified; solid: the certificate's own gain and certified level). "
            + ("" if n == 2 else "Projected on the planes of the projection figure. ") + "Paper Fig. AirCraftMultigains.")


FIGURES = (
    ("network", "The network against phi_u, and the tightened set V~", fig_network),
    ("zk", "Z_K, its boundary and the certified ellipsoid", fig_zk),
    ("zk_slices", "Slices through the touch point", fig_zk_slices),
    ("level_slices", "Slices through the witness of the level", fig_level_slices),
    ("level_projections", "Projections of the certified ellipsoid", fig_level_projections),
    ("direct", "The exact admissible set and the ellipsoid certified on phi_u (direct method)", fig_direct),
    ("invariance", "Invariance in the original coordinates", fig_invariance),
    ("epsilon", "Box tree: depth, where the leaves are, the error around the witness", fig_epsilon),
    ("direct_tree", "The direct proof tree", fig_direct_tree),
    ("tightness", "Tightness: certified level against the exact-constraint limit", fig_tightness),
    ("multigains", "PI sets for several decay rates", fig_multigains),
    ("controllers", "Controller comparison", fig_controllers),
)

#: The figures of a format-3 certificate drawn once for each input (file ``fig_<name>_<input>.png``),
#: from the input's own subject (:class:`verify.report.data.InputView`) and analysis.
FIGURES_PER_INPUT = (
    ("network", "The network against phi_u, and the tightened set V~", fig_network),
    ("epsilon", "Box tree: depth, where the leaves are, the error around the witness", fig_epsilon),
)

#: The figures of a format-3 certificate drawn once (all inputs together).
FIGURES_MULTI = (
    ("level_slices", "Slices through the witness of the level", fig_level_slices),
    ("level_projections", "Projections of the certified ellipsoid", fig_level_projections),
    ("invariance", "Invariance in the original coordinates", fig_invariance_multi),
    ("tightness", "Tightness: certified level against the exact-constraint limits", fig_tightness_multi),
    ("multigains", "PI sets for several decay rates", fig_multigains_multi),
)
