"""The report page: one self-contained HTML file (inline CSS, no script, no external URL).

Every value is escaped; every image is a PNG file beside the page, referenced by a relative name.
"""

from __future__ import annotations

import html
import math
import platform
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from verify.report.analysis import Analysis, tightness
from verify.report.data import Subject

CSS = """
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; margin: 0 auto; max-width: 1200px;
       padding: 1em 2em 3em; color: #222; line-height: 1.4; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; } h2 { border-bottom: 1px solid #ccc; padding-bottom: 0.2em; margin-top: 1.6em; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.92em; }
th, td { border: 1px solid #ddd; padding: 0.25em 0.6em; text-align: left; vertical-align: top; }
th { background: #f4f4f4; font-weight: 600; }
code, pre { font-family: "DejaVu Sans Mono", Menlo, Consolas, monospace; font-size: 0.9em; }
pre { background: #f6f8fa; padding: 0.7em 1em; overflow-x: auto; border: 1px solid #e1e4e8; }
figure { margin: 1.2em 0; } figure img { max-width: 100%; border: 1px solid #eee; }
figcaption { font-size: 0.9em; color: #444; max-width: 1100px; }
.verdict { font-size: 1.15em; padding: 0.5em 0.8em; border-radius: 4px; display: inline-block; }
.ok { background: #e6f4ea; border: 1px solid #55A868; } .bad { background: #fce8e6; border: 1px solid #C44E52; }
.neutral { background: #fff8e1; border: 1px solid #CCB974; }
nav a { margin-right: 1em; } .muted { color: #666; font-size: 0.9em; }
"""


#: The parameters and return value every ``*_section(subject, an)`` function shares (added to its docstring).
_SECTION_DOC = """
    Parameters
    ----------
    subject, an
        The report subject and its analysis.

    Returns
    -------
    str
        An HTML fragment (empty when the section does not apply).
    """


def _section_doc(func: Any) -> Any:
    func.__doc__ = f"{func.__doc__}\n{_SECTION_DOC}"
    return func


def esc(x: Any) -> str:
    """HTML-escape ``str(x)`` for any value ``x`` (quotes included): text safe inside an element or an attribute."""
    return html.escape(str(x), quote=True)


def fmt(x: Any, digits: int = 6) -> str:
    """A number for display (the exact decimal strings of a certificate are shown as they are)."""
    if x is None:
        return "—"
    if isinstance(x, str):
        return x
    if isinstance(x, bool):
        return str(x)
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, (float, np.floating)):
        v = float(x)
        if not math.isfinite(v):
            return str(v)
        return f"{v:.{digits}g}"
    if isinstance(x, (list, tuple, np.ndarray)):
        return "[" + ", ".join(fmt(v, digits) for v in x) + "]"
    return str(x)


def table(rows: Iterable[Sequence[Any]], header: Sequence[str] | None = None, *, raw: bool = False) -> str:
    """An HTML table; cells are escaped unless ``raw`` (then they must already be HTML)."""
    out = ["<table>"]
    if header:
        out.append("<tr>" + "".join(f"<th>{esc(h)}</th>" for h in header) + "</tr>")
    for row in rows:
        cells = [c if raw else esc(c) for c in row]
        if header is None and len(cells) == 2:
            out.append(f"<tr><th>{cells[0]}</th><td>{cells[1]}</td></tr>")
        else:
            out.append("<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def _section(ident: str, title: str, body: str) -> str:
    return f'<section id="{ident}"><h2>{title}</h2>{body}</section>'


#: Title and introduction of the sections that are one paragraph and one table, by section id.
_TABLE_SECTIONS = {
    "direct-proof": ("The direct proof at a glance",
                     "The certificate's <code>proof.direct_tree</code> bisects a root box containing E(P, level); the "
                     "kernel closes each leaf as outside the ellipsoid (exact tangent-plane bound) or inside the "
                     "admissible set (arb enclosure of phi_u(z, Kz) within ±u_bar)."),
    "epsilon-proof": ("The error-bound proof at a glance",
                      "The certificate's <code>proof.epsilon_tree</code> bisects the workspace at midpoints; on every "
                      "leaf box the kernel re-evaluates a rigorous enclosure of |phi_u/u_scale − N| (arb balls, exact "
                      "network weights) and checks it against ε: first order (mean value, Clarke gradient of N) or "
                      "second order (a Taylor model of phi_u with an interval Hessian; N exact on each activation "
                      "piece of the box, bounded by weak LP duality with the certificate's multipliers)."),
    "tightness": ("Tightness",
                  "How much of the exact constraint |phi_u(z, Kz)| ≤ u_bar the certified ellipsoid uses: the level "
                  "against the largest level for which E(P, c) satisfies the exact constraint (by ray casting on "
                  "phi_u, no network, no workspace)."),
    "invariance-summary": ("Invariance simulation",
                           "The true nonlinear closed loop under μ_K from states sampled in X_K (a consistency check "
                           "of the maps and the level, not a proof)."),
}


def _table_section(ident: str, rows: Iterable[Sequence[Any]]) -> str:
    title, intro = _TABLE_SECTIONS[ident]
    return _section(ident, title, f"<p>{intro}</p>" + table(rows))


def matrix_html(M: Any) -> str:
    """The matrix ``M`` (rows of numbers) as a ``<table>`` element of numbers (8 significant digits)."""
    rows = [[esc(fmt(v, 8)) for v in r] for r in M]
    return "<table>" + "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in rows) + "</table>"


def _verdict_block(an: Analysis, subject: Subject) -> str:
    k = an.kernel
    if k is None:
        why = an.skipped.get("kernel", "not run")
        return f'<p class="verdict neutral">Kernel verdict: not available ({esc(why)})</p>'
    if not k.get("valid"):
        if k.get("status") == "inconclusive":
            return ('<p class="verdict neutral">Kernel verdict: INCONCLUSIVE — the certificate claims nothing '
                    '(status "inconclusive")</p>')
        return (f'<p class="verdict bad">Kernel verdict: INVALID — link <code>{esc(k.get("link"))}</code>: '
                f'{esc(k.get("reason"))}</p>')
    if k.get("status") == "refuted":
        return '<p class="verdict ok">Kernel verdict: VALID REFUTATION — the counterexample re-evaluates as one</p>'
    trees = [f"{label}: {k[key]} leaves" for key, label in (("epsilon_leaves", "epsilon box tree"),
                                                             ("inclusion_leaves", "inclusion tree"),
                                                             ("direct_leaves", "direct box tree")) if k.get(key) is not None]
    return (f'<p class="verdict ok">Kernel verdict: VALID — every link holds ({esc(", ".join(trees))}), '
            "re-checked by <code>verify check</code> when this page was written</p>")


def informational(cert: Mapping[str, Any], key: str) -> Mapping[str, Any] | None:
    """An informational object of a certificate: ``summary[key]`` (format 2), else the top-level
    field of format 1 (``gain``, ``tools``); None when absent. Never trusted by the kernel."""
    summary = cert.get("summary")
    for where in (summary if isinstance(summary, Mapping) else {}, cert):
        obj = where.get(key)
        if isinstance(obj, Mapping):
            return obj
    return None


@_section_doc
def summary_section(subject: Subject, an: Analysis) -> str:
    """The HTML of the summary section: model, network, gain, workspace, epsilon, level and their sources."""
    rows: list[tuple[str, str]] = []
    m = subject.model
    net = subject.network
    rows.append(("Model", esc(subject.model_name) + (f" (config <code>{esc(subject.config)}</code>)" if subject.config else "")
                 + (f"<br><span class='muted'>{esc(m.description)}</span>" if m is not None and m.description else "")))
    if m is not None:
        rows.append(("States / flat outputs / input", esc(f"x = ({', '.join(m.state_names)}), z = ({', '.join(m.flat_names)}), "
                                                         f"u = {m.input_name}, flat input v")))
        maps = subject.cert.get("system", {}).get("maps", {}) if isinstance(subject.cert.get("system"), Mapping) else {}
        if maps.get("phi_u"):
            rows.append(("phi_u(z, v)", f"<code>{esc(maps['phi_u'])}</code>"))
        params = subject.cert.get("system", {}).get("parameters", {})
        if params:
            rows.append(("Parameters", esc(", ".join(f"{k} = {v}" for k, v in params.items()))))
    scale_note = " (the network approximates phi_u / u_scale)" if net is not None else ""
    rows.append(("Input bound", esc(f"|u| ≤ u_bar = {subject.cert.get('u_bar')}, u_scale = {subject.cert.get('u_scale', 1)}"
                                   + scale_note)))
    if net is None:
        rows.append(("Method", ("<b>direct</b>: no network and no workspace; E(P, level) ⊂ {z : |phi_u(z, Kz)| ≤ u_bar} "
                               "is proven on phi_u itself (a box tree with rigorous enclosures, <code>proof.direct_tree</code>)")))
        return _summary_rest(subject, an, rows)
    ws = subject.cert.get("workspace", {})
    rows.append(("Workspace Z_w", esc(", ".join(f"{nm} ∈ [{a}, {b}]" for nm, a, b in
                                                  zip(net.inputs, ws.get("lower", []), ws.get("upper", []))))))
    layers = "-".join(map(str, net.layer_sizes))
    netrow = f"inputs ({esc(', '.join(net.inputs))}), layers {esc(layers)} ({net.n_hidden} hidden neurons)"
    f = an.facts
    if f is not None:
        netrow += (f"<br>{f.regions} full-dimensional activation regions in Z_w; stable neurons: {f.stable_neurons} of "
                   f"{f.neurons} ({len(f.stable_active)} always active{esc(_neuron_list(f.stable_active))}, "
                   f"{len(f.stable_inactive)} dead{esc(_neuron_list(f.stable_inactive))})"
                   f"<br>exact Lipschitz constant (2-norm of the inputs): {esc(fmt(f.lipschitz, 8))}; "
                   f"output range over Z_w: [{esc(fmt(f.vertex_min, 8))}, {esc(fmt(f.vertex_max, 8))}]")
    rows.append(("Network", netrow))
    return _summary_rest(subject, an, rows)


def _summary_rest(subject: Subject, an: Analysis, rows: list[tuple[str, str]]) -> str:
    net = subject.network
    g = subject.gain
    if g is not None:
        gobj: Mapping[str, Any] = informational(subject.cert, "gain") or {}
        grow = (f"<code>{esc(g.name)}</code> ({esc(gobj.get('kind', g.kind))}"
                + (f"; {esc(gobj.get('objective'))}" if gobj.get("objective") else "") + ")"
                + f"<br>K = {esc(fmt([str(v) for v in subject.cert.get('K', [])]))}, κ = {esc(subject.cert.get('kappa'))}"
                + "<br>P =" + matrix_html(subject.cert.get("P", []))
                + "".join(f"<br><span class='muted'>{esc(s)}</span>" for s in gobj.get("notes", []) or []))
        rows.append(("Gain", grow))
    if subject.epsilon is not None and net is not None:
        el = subject.epsilon_lower
        erow = (f"certified ε ≤ <b>{esc(subject.epsilon_exact)}</b> (network output units)" if subject.status == "verified"
                else f"ε = <b>{esc(subject.epsilon_exact)}</b> (network output units), <b>not checked</b> (the kernel finds "
                     f"the certificate {esc(subject.status or 'unchecked')})")
        if el is not None:
            erow += (f"<br>witness: error ≥ {esc(fmt(el.get('value'), 10))} at "
                     f"({esc(', '.join(f'{nm} = {fmt(v, 8)}' for nm, v in zip(net.inputs, el.get('point') or [])))})")
            try:
                erow += f"; ratio ε / witness = {float(subject.epsilon) / float(el['value']):.5f}"
            except (TypeError, ValueError, ZeroDivisionError, KeyError):
                pass
        if subject.bound is not None:
            erow += f"<br>tightened constraint |N| ≤ u_bar/u_scale − ε = {esc(fmt(subject.bound, 10))}"
        rows.append(("Error bound ε", erow))
    if subject.level is not None:
        if subject.status == "verified":
            lrow = f"certified level c = <b>{esc(subject.level_exact)}</b>: E(P, c) = {{z : z'Pz ≤ c}} ⊂ Z_K ∩ Z_w"
        else:
            lrow = (f"computed level c = <b>{esc(subject.level_exact)}</b>, <b>not proven</b> (the kernel finds the "
                    f"certificate {esc(subject.status or 'unchecked')})")
        lu = subject.level_upper
        if lu is not None:
            lrow += (f"<br>upper bound {esc(lu.get('value'))} (the point "
                     f"[{esc(', '.join(fmt(float(v), 8) for v in lu.get('point') or []))}] of the complement)")
        act = subject.summary.get("active_piece")
        if isinstance(act, Mapping):
            lrow += "<br>attained on: " + esc(_active(act))
        r = tightness(subject, an)
        if r is not None and an.ray is not None:
            lrow += (f"<br>tightness ratio level / exact-constraint limit (ray cast {fmt(an.ray.limit, 8)}) = "
                     f"<b>{r:.4f}</b>")
        rows.append(("Level", lrow))
    if subject.status is not None:
        rows.append(("Status (the kernel's verdict)", f"<code>{esc(subject.status)}</code>"
                     + (f" ({esc(subject.cert.get('reason'))})" if subject.cert.get("reason") else "")))
    return _section("summary", "Summary", table(rows, raw=True))


def _neuron_list(pairs: Sequence[tuple[int, int]]) -> str:
    return " [" + ", ".join(f"L{k + 1}.{j + 1}" for k, j in pairs) + "]" if pairs else ""


def _active(act: Mapping[str, Any]) -> str:
    if act.get("kind") == "network":
        return (f"the network bound ({'+' if act.get('sign', 1) > 0 else '−'}), region {act.get('region')} "
                f"(pattern {act.get('pattern')})")
    if act.get("kind") == "workspace":
        return f"the workspace face {act.get('input')} = {act.get('value')} ({act.get('side')})"
    return str(dict(act))


def direct_section(subject: Subject) -> str:
    """The HTML of the direct method's proof section (its box tree).

    Parameters
    ----------
    subject
        The report subject.

    Returns
    -------
    str
        An HTML fragment (empty when the section does not apply).
    """
    tree = subject.direct_tree
    if tree is None or not subject.direct:
        return ""
    kinds = list(tree.kinds)
    rows = [
        ("leaf boxes", (f"{tree.leaves} ({kinds.count('inside')} inside the admissible set, {kinds.count('outside')} "
                       "outside the ellipsoid)")),
        ("maximum depth", str(tree.max_depth)),
        ("splits per coordinate", ", ".join(f"z{i + 1}: {int(s)}" for i, s in enumerate(tree.splits))),
    ]
    if subject.direct_root is not None:
        lo, hi = subject.direct_root
        rows.append(("root box", ", ".join(f"z{i + 1} ∈ [{fmt(a)}, {fmt(b)}]" for i, (a, b) in enumerate(zip(lo, hi)))))
    return _table_section("direct-proof", rows)


@_section_doc
def epsilon_section(subject: Subject, an: Analysis) -> str:
    """The HTML of the error-bound proof at a glance: the box tree's leaves, depths and widths."""
    tree = subject.tree
    if tree is None or subject.network is None:
        return ""
    names = subject.network.inputs
    widths = tree.upper - tree.lower
    rows = [
        ("leaf boxes", f"{tree.leaves} ({list(tree.kinds).count('first')} first-order, {list(tree.kinds).count('taylor')} second-order)"),
        ("maximum depth", str(tree.max_depth)),
        ("splits per input", ", ".join(f"{nm}: {int(s)}" for nm, s in zip(names, tree.splits))),
        ("smallest leaf width per input", ", ".join(f"{nm}: {fmt(float(w), 4)}" for nm, w in zip(names, widths.min(axis=0)))),
    ]
    from verify.report.figures import worst_leaf

    wl = worst_leaf(subject)
    if wl is not None:
        box = ", ".join(f"{nm} ∈ [{fmt(a, 7)}, {fmt(b, 7)}]" for nm, a, b in zip(names, wl["lower"], wl["upper"]))
        rows.append(("worst leaf (largest enclosure)", f"{box}; bound {fmt(wl.get('bound'), 9)}"))
    el = subject.epsilon_lower
    if el is not None and el.get("point") is not None:
        pt = [float(v) for v in el["point"]]
        k = tree.leaf_containing(pt)
        where = f" (in leaf box {k}, depth {int(tree.depth[k])})" if k is not None else ""
        rows.append(("witness (worst error found)", f"{fmt(pt, 8)}, error {fmt(el.get('value'), 10)}{where}"))
    sp = subject.summary.get("second_pass_epsilon")
    if isinstance(sp, Mapping):
        rows.append(("second pass (MILP search)", f"{sp.get('status')}: {sp.get('reason')}"))
    return _table_section("epsilon-proof", rows)


@_section_doc
def sweep_section(sweep: Any) -> str:
    """The HTML of a ``verify sweep``: one table row per network (how large a network is needed)."""
    rows = [("-".join(map(str, r.hidden)), fmt(r.sampled_max_error, 4), esc(r.epsilon), fmt(r.epsilon_ratio, 5), str(r.leaves),
             esc(r.level), fmt(r.level_ratio, 4) if r.level_ratio is not None else "—", str(r.regions), fmt(r.certify_seconds, 3),
             fmt(r.check_seconds, 3), esc(r.status)) for r in sweep.rows]
    ref = esc(sweep.reference_level) if sweep.reference_level is not None else "not computed"
    body = (f"<p>verify sweep of {esc(sweep.model)} (gain {esc(sweep.gain)}): the direct route's certified level on "
            f"phi_u, the reference, is {ref}.</p>" +
            table(rows, ["network", "sampled error", "epsilon", "epsilon / witness", "leaves", "level", "level / reference",
                         "regions", "certify s", "check s", "status"]))
    return _section("sweep", "How large a network?", body)


@_section_doc
def tightness_section(subject: Subject, an: Analysis) -> str:
    """The HTML of the tightness section: level / exact-constraint limit (ray cast)."""
    if an.ray is None or subject.level is None:
        why = an.skipped.get("ray")
        return _section("tightness", "Tightness", '<p class="muted">Not computed' + (f": {esc(why)}" if why else "")
                        + "</p>") if subject.gain is not None else ""
    r = an.ray
    ratio = tightness(subject, an)
    rows = [
        ("certified level", subject.level_exact or fmt(subject.level)),
        ("exact-constraint limit (ray cast, an upper estimate)", (f"{fmt(r.limit, 10)} ({r.directions} directions, "
                                                                 f"{r.crossings} crossings, refined: {r.refined})")),
        ("limit point z", fmt(r.point.tolist(), 8)),
        ("tightness ratio level / limit", "—" if ratio is None else f"{ratio:.5f} (a lower estimate of the true ratio)"),
    ]
    return _table_section("tightness", rows)


@_section_doc
def invariance_section(subject: Subject, an: Analysis) -> str:
    """The HTML of the invariance-simulation summary."""
    rep = an.invariance
    if rep is None:
        why = an.skipped.get("invariance")
        if why is None or subject.gain is None:
            return ""
        return _section("invariance-summary", "Invariance simulation", f'<p class="muted">Not run: {esc(why)}</p>')
    rows = [
        ("initial states in X_K", f"{rep.samples} ({rep.boundary} on the boundary), all integrated nonlinearly"),
        ("horizon", f"{rep.t_final:g} s, {rep.grid_points} grid points, seed {list(rep.seeds)}"),
        ("worst decay ratio max V(t) / (V(0) e^(−κt))", fmt(rep.worst_decay_ratio, 8) + " (≤ 1 required)"),
        ("worst input ratio max |u(t)| / u_bar", fmt(rep.worst_input_ratio, 8) + " (≤ 1 required)"),
        ("max V_x(x(t)) / level", fmt(rep.max_V_over_c, 8) + " (≤ 1 required)"),
        ("largest deviation from the linear prediction", fmt(rep.max_linear_deviation, 3)),
        ("all within tolerance", "yes" if rep.all_ok else "NO"),
    ]
    return _table_section("invariance-summary", rows)


@_section_doc
def multigains_section(subject: Subject, an: Analysis) -> str:
    """The HTML of the comparison of gain presets (kappa, level, ellipsoid volume)."""
    if not an.multigains:
        return ""
    rows = []
    for g in an.multigains:
        rows.append((g.label, fmt(g.kappa), fmt(g.level, 8) if g.level is not None else f"— ({g.note})",
                     fmt(g.volume, 6), "certified" if g.certified else "QP optimum, not certified",
                     fmt([round(float(k), 6) for k in g.K])))
    return _section("multigains-table", "PI sets for several decay rates",
                    table(rows, ["gain", "κ", "level", "volume of E(P, level)", "status", "K"])
                    + '<p class="muted">To certify one of them: <code>verify certify MODEL --gain NAME</code> with an '
                      "<code>lmi</code> preset of that κ in the model's gains.toml.</p>")


def controllers_section(subject: Subject, an: Analysis, figure_html: str) -> str:
    """The HTML of the controller comparison (compute time, constraint, convergence).

    Parameters
    ----------
    subject, an
        The report subject and its analysis.
    figure_html
        The HTML of the controllers' figure (empty if it was skipped).

    Returns
    -------
    str
        An HTML fragment (empty when the section does not apply).
    """
    sims = an.simulations
    if not sims:
        return ""
    rows = []
    for r in sims["runs"]:
        ms = r.get("compute_ms") or {}
        rows.append((r.get("controller"), r.get("case", "—"),
                     "no" if r.get("applicable", True) is False else "yes",
                     fmt(ms.get("max")), fmt(ms.get("mean")), fmt(r.get("constraint_ok")), fmt(r.get("converged")),
                     r.get("reason", "") or ""))
    return _section("controllers", "Controller comparison",
                    f"<p class='muted'>From <code>{esc(_basename(sims['source']))}</code>.</p>"
                    + table(rows, ["controller", "case", "applicable", "max CT (ms)", "mean CT (ms)", "constraint ok",
                                   "converged", "note"]) + figure_html)


def _basename(p: str) -> str:
    from pathlib import Path

    return Path(p).name


def audit_section(audit: Mapping[str, Any] | None) -> str:
    """The HTML of the audit section (output range, regions, Lipschitz constant, stable neurons, claim).

    Parameters
    ----------
    audit
        The ``verify audit --json`` object, or None.

    Returns
    -------
    str
        An HTML fragment (empty when the section does not apply).
    """
    if not audit:
        return ""
    rows: list[tuple[str, str]] = [
        ("network file", f"{audit.get('network')} ({audit.get('format')}, input names from the {audit.get('input_names_from')})"),
        ("output range over Z_w", fmt(audit.get("output_range"), 10)),
        ("regions", fmt(audit.get("regions"))),
        ("stable neurons", f"{audit.get('stable_neurons')} of {audit.get('neurons')} ({audit.get('dead_neurons')} dead)"),
        ("Lipschitz constant (2-norm)", fmt(audit.get("lipschitz"), 10)),
        ("certified ε / witness", f"{audit.get('epsilon_exact')} / {fmt((audit.get('epsilon_lower') or {}).get('value'), 10)}"),
    ]
    if "claim" in audit:
        rows.append(("claimed ε", f"{audit.get('claimed_epsilon')}: {str(audit['claim']).upper()} — {audit.get('reason')}"))
        cx = audit.get("counterexample")
        if cx:
            rows.append(("counterexample", (f"point {fmt(cx.get('point'), 10)} ({', '.join(audit.get('inputs', []))}), "
                                           f"error {fmt(cx.get('error'), 10)}")))
    if audit.get("level"):
        lv = audit["level"]
        rows.append(("level for the gain", (f"{lv.get('gain')}: {lv.get('level_exact') or lv.get('status')}; tightness "
                                           f"ratio {fmt(lv.get('tightness_ratio'))}")))
    for w in audit.get("warnings", []):
        rows.append(("warning", str(w)))
    return _section("audit", "Audit", table(rows))


def versions_section(tools: Mapping[str, Any] | None) -> str:
    """The HTML of the versions section (Python and the installed libraries).

    Parameters
    ----------
    tools
        The certificate's ``tools`` record, or None.

    Returns
    -------
    str
        An HTML fragment (empty when the section does not apply).
    """
    from importlib import metadata

    rows = [("python", platform.python_version())]
    for dist in ("flatcert", "numpy", "scipy", "pyomo", "highspy", "python-flint", "clarabel", "matplotlib"):
        try:
            rows.append((dist, metadata.version(dist)))
        except metadata.PackageNotFoundError:
            rows.append((dist, "not installed"))
    if tools:
        rows.append(("certificate produced by", ", ".join(f"{k} {v}" for k, v in tools.items())))
    return _section("versions", "Tool and dependency versions", table(rows, ["package", "version"]))


def reproduce_section(commands: Sequence[str]) -> str:
    """The HTML of the shell command lines ``commands`` that reproduce the report (empty without any)."""
    if not commands:
        return ""
    return _section("reproduce", "Reproduce", "<pre>" + "\n".join(esc(c) for c in commands) + "</pre>")


def notes_section(an: Analysis, figure_skips: Mapping[str, str]) -> str:
    """The HTML of the list of what is not shown and why.

    Parameters
    ----------
    an
        The report's analysis (its ``skipped`` reasons).
    figure_skips
        Figure name -> why it was skipped.

    Returns
    -------
    str
        An HTML fragment (empty when the section does not apply).
    """
    items = [(k, v) for k, v in an.skipped.items()] + [(f"figure {k}", v) for k, v in figure_skips.items()]
    if not items:
        return ""
    return _section("notes", "Not shown", "<ul>" + "".join(f"<li><b>{esc(k)}</b>: {esc(v)}</li>" for k, v in items) + "</ul>")


def figure_html(name: str, title: str, caption: str) -> str:
    """The HTML of one figure: title, image and caption.

    Parameters
    ----------
    name
        The PNG file name (beside ``index.html``).
    title, caption
        Text shown above and below the image.

    Returns
    -------
    str
        A ``<figure>`` element.
    """
    return (f'<figure id="fig-{esc(name)}"><h3>{esc(title)}</h3><img src="{esc(name)}" alt="{esc(title)}">'
            f"<figcaption>{esc(caption)}</figcaption></figure>")


def page(title: str, body: Sequence[str]) -> str:
    """The whole HTML page: inline CSS, navigation and the sections.

    Parameters
    ----------
    title
        The page title.
    body
        HTML sections in order (empty strings are left out).

    Returns
    -------
    str
        A complete HTML document (no script, no external URL).
    """
    nav = ('<nav><a href="#summary">Summary</a><a href="#figures">Figures</a><a href="#epsilon-proof">Error bound</a>'
           '<a href="#tightness">Tightness</a><a href="#reproduce">Reproduce</a><a href="#versions">Versions</a></nav>')
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<title>{esc(title)}</title>\n<style>{CSS}</style>\n</head>\n<body>\n<h1>{esc(title)}</h1>\n{nav}\n"
            + "\n".join(b for b in body if b) + "\n</body>\n</html>\n")


def verdict_block(an: Analysis, subject: Subject) -> str:
    """The HTML of the kernel's verdict block (valid, refuted, inconclusive or rejected).

    Parameters
    ----------
    an, subject
        The report's analysis and subject.

    Returns
    -------
    str
        An HTML fragment (empty when the section does not apply).
    """
    return _verdict_block(an, subject)
