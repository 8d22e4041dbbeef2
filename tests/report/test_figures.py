"""Every figure of the report, inspected with matplotlib's API (issue 15, "Figures").

The report is rendered for the shipped Quad1D certificate (with a small simulations file written
here, so that the controller comparison is drawn too) and for a small two-input certificate
(``flatcert-certificate/3``, certified in-process from ``tests/multi_input_models.py``); the
figures are captured where they would be saved (``verify.report.figures._save`` is replaced).
On each:

* every Axes has a non-empty x and y label (and z label in 3-D), except the intentional
  exceptions: colour bars, which label their long axis only;
* every title, axis label and legend text lies within the figure's canvas after drawing, and the
  titles and axis labels of different Axes do not overlap;
* figures whose colours carry a meaning (facet kinds, controllers, gains, constraints, markers)
  have a legend; colour bars are labelled;
* integer axes (tree depths, counts) have integer ticks;
* controllers: one colour/line style/marker per controller, the bounds in a colour no controller
  uses and named in the legend; Z_K in 3-D: the z axis named z3 and the colour key a legend.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("matplotlib", reason="reports need matplotlib (extra 'report')")

from matplotlib.colors import to_rgba

from verify.report import figures as figs
from verify.report import report_certificate

ROOT = Path(__file__).resolve().parent.parent.parent
QUAD1D_CERT = ROOT / "proofs" / "quad1d.json"

#: Figures whose colours carry a meaning and so must have a legend (in an Axes or the figure).
NEEDS_LEGEND = {"fig_zk", "fig_epsilon", "fig_tightness", "fig_multigains", "fig_controllers", "fig_invariance",
                "fig_level_slices", "fig_level_projections", "fig_epsilon_u1", "fig_epsilon_u2"}
#: The quad1d report's figures (the paper's set for a 3-D flat space, plus the controllers).
QUAD1D_FIGURES = {"fig_network", "fig_zk", "fig_zk_slices", "fig_invariance", "fig_epsilon", "fig_tightness",
                  "fig_multigains", "fig_controllers"}


def _simulations(path: Path) -> Path:
    """A simulations file with three controllers: two with the same trajectory (one would hide
    the other), one saturating the input at +u_bar (drawn against the bound lines); only the
    first two rely on a verified certificate."""
    t = np.linspace(0.0, 4.0, 201)
    x = np.stack([-2.0 * np.exp(-t), 2.0 * t * np.exp(-t), np.zeros_like(t)], axis=1)
    u_same = 0.1 * np.exp(-t[:-1])
    u_sat = np.minimum(0.1745, 0.3 * np.exp(-t[:-1]))
    cert = {"certificate": {"status": "verified", "model": "quad1d"}}
    runs = [{"controller": c, "case": 1, "applicable": True, "t": t.tolist(), "x": x.tolist(), "u": u.tolist(),
             "settings": s, "u_bar": 0.1745}
            for c, u, s in (("clf", u_same, cert), ("fmpc", u_same, cert), ("qmpc", u_sat, {}))]
    path.write_text(json.dumps(runs))
    return path


def _render(cert: Path, out: Path, **kw: Any) -> dict[str, tuple[Any, str]]:
    """Compute the report of ``cert`` and build its figures; the figures, by file stem, with the
    page. The figures are kept instead of saved (the checks below draw each once; the PNG files
    themselves are tested in ``test_report.py``)."""
    drawn: dict[str, Any] = {}

    def keep(fig: Any, path: Path) -> None:
        drawn[Path(path).stem] = fig

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(figs, "_save", keep)
        res = report_certificate(cert, out, **kw)
    assert {Path(f).stem for f in res.figures} == set(drawn), res.skipped
    html = res.index.read_text(encoding="utf-8")
    return {name: (fig, html) for name, fig in drawn.items()}


@pytest.fixture(scope="module")
def quad1d_figures(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Any, str]]:
    tmp = tmp_path_factory.mktemp("fig_quad1d")
    return _render(QUAD1D_CERT, tmp / "report", simulations=_simulations(tmp / "simulations.json"))


@pytest.fixture(scope="module")
def multi_figures(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Any, str]]:
    from tests.multi_input_models import TWO_INPUT, write_folder
    from verify.certify.certificate import write_certificate
    from verify.certify.pipeline import certify_model

    tmp = tmp_path_factory.mktemp("fig_two_input")
    outcome = certify_model(str(write_folder(tmp / "model", TWO_INPUT, ("z1", "z2", "v1", "v2"))))
    assert outcome.status.value == "verified", outcome.certificate.get("reason")
    write_certificate(outcome.certificate, tmp / "cert.json")
    return _render(tmp / "cert.json", tmp / "report")


def _is_colorbar(ax: Any) -> bool:
    return getattr(ax, "_colorbar", None) is not None


def _axes(fig: Any) -> Iterator[Any]:
    yield from fig.get_axes()


def _texts(fig: Any) -> list[Any]:
    out = []
    for ax in fig.get_axes():
        out += [ax.title, ax._left_title, ax._right_title, ax.xaxis.label, ax.yaxis.label]
        if ax.name == "3d":
            out.append(ax.zaxis.label)
        if ax.get_legend() is not None:
            out += list(ax.get_legend().get_texts())
    for leg in fig.legends:
        out += list(leg.get_texts())
    return [t for t in out if t.get_text() and t.get_visible()]


def check_labels(name: str, fig: Any) -> None:
    for k, ax in enumerate(_axes(fig)):
        where = f"{name}, axes {k} ({ax.get_title()!r})"
        if _is_colorbar(ax):  # the intentional exception: a colour bar labels its long axis only
            long_axis = ax.yaxis if ax._colorbar.orientation == "vertical" else ax.xaxis
            assert long_axis.label.get_text().strip(), f"{where}: colour bar without a label"
            continue
        assert ax.get_xlabel().strip(), f"{where}: no x label"
        assert ax.get_ylabel().strip(), f"{where}: no y label"
        if ax.name == "3d":
            assert ax.get_zlabel().strip(), f"{where}: no z label"


def check_inside(name: str, fig: Any) -> None:
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    box, eps = fig.bbox, 1.0  # pixels
    for t in _texts(fig):
        e = t.get_window_extent(renderer)
        assert e.x0 >= box.x0 - eps and e.x1 <= box.x1 + eps and e.y0 >= box.y0 - eps and e.y1 <= box.y1 + eps, \
            f"{name}: text {t.get_text()!r} is clipped ({e} outside {box})"


def check_no_collision(name: str, fig: Any) -> None:
    """No title or axis label of one Axes runs into a title or axis label of another (the 3-D
    panels' z labels used to run into the next panel's y label)."""
    renderer = fig.canvas.get_renderer()
    per_axes = []
    for ax in fig.get_axes():
        texts = [ax.title, ax.xaxis.label, ax.yaxis.label] + ([ax.zaxis.label] if ax.name == "3d" else [])
        per_axes.append([(t.get_text(), t.get_window_extent(renderer)) for t in texts if t.get_text()])
    for i, a in enumerate(per_axes):
        for b in per_axes[i + 1:]:
            for ta, ea in a:
                for tb, eb in b:
                    assert not ea.overlaps(eb), f"{name}: {ta!r} runs into {tb!r}"


def check_legend(name: str, fig: Any) -> None:
    if name in NEEDS_LEGEND:
        legends = list(fig.legends) + [ax.get_legend() for ax in fig.get_axes() if ax.get_legend() is not None]
        assert legends and any(leg.get_texts() for leg in legends), f"{name}: colours carry meaning but no legend"


def check_integer_axes(name: str, fig: Any) -> int:
    """Depth and count axes: every tick inside the view at an integer. Returns how many were checked."""
    checked = 0
    for ax in fig.get_axes():
        for axis in (ax.xaxis, ax.yaxis):
            label = axis.label.get_text()
            if not label.startswith(("depth", "leaf boxes", "inside leaves")):
                continue
            lo, hi = sorted(axis.get_view_interval())
            ticks = [v for v in axis.get_majorticklocs() if lo - 1e-9 <= v <= hi + 1e-9]
            assert ticks, f"{name}: no tick on {label!r}"
            assert all(abs(v - round(v)) < 1e-9 for v in ticks), f"{name}: {label!r} has ticks {ticks}"
            checked += 1
    return checked


def check_all(figures: dict[str, tuple[Any, str]]) -> None:
    for name, (fig, _) in sorted(figures.items()):
        check_labels(name, fig)
        check_legend(name, fig)
        check_inside(name, fig)
        check_no_collision(name, fig)
        if name.startswith("fig_epsilon"):
            assert check_integer_axes(name, fig) >= 2, f"{name}: the depth and count axes were not found"


# ------------------------------------------------------------------------------------------------
def test_quad1d_figures_are_labelled_and_inside(quad1d_figures: dict[str, tuple[Any, str]]) -> None:
    assert set(quad1d_figures) == QUAD1D_FIGURES
    check_all(quad1d_figures)


def test_two_input_figures_are_labelled_and_inside(multi_figures: dict[str, tuple[Any, str]]) -> None:
    assert {"fig_network_u1", "fig_network_u2", "fig_epsilon_u1", "fig_epsilon_u2", "fig_level_slices",
            "fig_invariance", "fig_tightness", "fig_multigains"} <= set(multi_figures)
    check_all(multi_figures)


def test_zk_in_3d_names_every_axis_and_has_its_colour_key(quad1d_figures: dict[str, tuple[Any, str]]) -> None:
    fig, _ = quad1d_figures["fig_zk"]
    axes = [ax for ax in fig.get_axes() if ax.name == "3d"]
    assert len(axes) == 3
    for ax in axes:
        assert (ax.get_xlabel(), ax.get_ylabel(), ax.get_zlabel()) == ("z1", "z2", "z3")
        assert "\n" not in ax.get_title()  # short titles: the key is in the legend, not in a title
    labels = [t.get_text() for leg in fig.legends for t in leg.get_texts()]
    assert any("network bound" in t for t in labels) and any("workspace" in t for t in labels), labels
    assert any(t.startswith("E(P,") for t in labels) and any("touch point" in t for t in labels), labels


def test_controllers_are_distinguishable_and_the_bounds_are_not_a_controller(
        quad1d_figures: dict[str, tuple[Any, str]]) -> None:
    fig, _ = quad1d_figures["fig_controllers"]
    state_ax, input_ax = fig.get_axes()
    assert state_ax.get_ylabel() == "x1 [model units]" and input_ax.get_ylabel() == "u [model units]"
    (leg,) = fig.legends
    handles = {t.get_text(): h for t, h in zip(leg.get_texts(), leg.legend_handles)}
    ctrl = {k: h for k, h in handles.items() if not k.startswith("input bound")}
    assert sorted(k.split(" ")[0] for k in ctrl) == ["clf", "fmpc", "qmpc"]
    assert "clf (verified certificate)" in ctrl and "qmpc" in ctrl
    styles = {(to_rgba(h.get_color()), str(h.get_linestyle()), h.get_marker()) for h in ctrl.values()}
    assert len(styles) == 3, styles
    assert len({s[1] for s in styles}) == 3 and len({s[2] for s in styles}) == 3  # not by colour alone
    (bound_key,) = [k for k in handles if k.startswith("input bound")]
    assert "0.1745" in bound_key
    ctrl_colors = {to_rgba(h.get_color()) for h in ctrl.values()}
    # the bound lines in the input panel: horizontal at +-u_bar, in a colour no controller has
    bounds = [ln for ln in input_ax.get_lines() if len(set(np.asarray(ln.get_ydata(), dtype=float))) == 1
              and abs(abs(float(ln.get_ydata()[0])) - 0.1745) < 1e-12]
    assert len(bounds) == 2 and all(to_rgba(ln.get_color()) not in ctrl_colors for ln in bounds)
    # clf and fmpc have the same trajectory: the certified ones are drawn above the other
    order: dict[tuple[float, ...], float] = {}
    for ln in state_ax.get_lines():
        order.setdefault(to_rgba(ln.get_color()), ln.get_zorder())
    zs = {k.split(" ")[0]: order[to_rgba(h.get_color())] for k, h in ctrl.items()}
    assert zs["clf"] > zs["qmpc"] and zs["fmpc"] > zs["qmpc"]


def test_epsilon_keeps_the_witness_inside_its_panels(quad1d_figures: dict[str, tuple[Any, str]]) -> None:
    """The shipped certificate's witness lies on a corner of the workspace: the panels' limits
    leave room around it, so its marker is drawn whole, inside the panel."""
    fig, _ = quad1d_figures["fig_epsilon"]
    cert = json.loads(QUAD1D_CERT.read_text())
    point = [float(x) for x in cert["epsilon_lower"]["point"]]
    corner = [min(abs(p - float(lo)), abs(p - float(hi))) < 1e-9
              for p, lo, hi in zip(point, cert["workspace"]["lower"], cert["workspace"]["upper"])]
    assert sum(corner) >= 2, "the shipped witness is no longer on a corner: this test needs another case"
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    stars = 0
    for ax in fig.get_axes()[1:]:
        if _is_colorbar(ax):
            continue
        for ln in ax.get_lines():
            if ln.get_marker() == "*":
                stars += 1
                e = ln.get_window_extent(renderer)
                assert ax.bbox.contains(e.x0, e.y0) and ax.bbox.contains(e.x1, e.y1), \
                    f"{ax.get_title()}: the witness marker {e} reaches outside the panel {ax.bbox}"
    assert stars == 2  # the leaf-density panel and the error panel


@pytest.mark.parametrize(("lo", "hi", "ticks"), [
    (1.0, 30000.0, [1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10000, 20000]),
    (1.5, 40.0, [2, 5, 10, 20]),
    (2.0, 4.0, [2, 3, 4]),  # less than a decade: the integers (was 2, 2.25, 2.5, ... with LogLocator)
    (1.2, 9.5, [3, 6, 9]),
    (3.0, 3.5, [3]),
    (3.2, 3.5, []),
])
def test_count_ticks_are_integers(lo: float, hi: float, ticks: list[int]) -> None:
    got = figs.count_ticks(lo, hi)
    assert all(float(v).is_integer() for v in got)
    assert got == [float(v) for v in ticks]
    assert figs.count_ticks(hi, lo) == got  # either order
