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


def _table_section(ident: str, rows: Iterable[Sequence[Any]], *, section_id: str | None = None,
                   title: str | None = None) -> str:
    title_, intro = _TABLE_SECTIONS[ident]
    return _section(section_id or ident, title or title_, f"<p>{intro}</p>" + table(rows))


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
    if isinstance(k.get("epsilon_leaves"), list) or isinstance(k.get("inclusion_leaves"), list):
        trees = _leaf_lists(k, subject)
    else:
        trees = [f"{label}: {k[key]} leaves" for key, label in (("epsilon_leaves", "epsilon box tree"),
                                                                 ("inclusion_leaves", "inclusion tree"),
                                                                 ("direct_leaves", "direct box tree")) if k.get(key) is not None]
    return (f'<p class="verdict ok">Kernel verdict: VALID — every link holds ({esc(", ".join(trees))}), '
            "re-checked by <code>verify check</code> when this page was written</p>")


def _leaf_lists(k: Mapping[str, Any], subject: Subject) -> list[str]:
    """The kernel's per-constraint leaf counts of a format-3 certificate, one phrase per tree kind:
    ``epsilon box trees: u1 8, u2 4 leaves (12 in all)``."""
    names = list(k.get("inputs") or [c.name for c in subject.constraints])
    out = []
    for key, label in (("epsilon_leaves", "epsilon box trees"), ("inclusion_leaves", "inclusion trees")):
        vals = k.get(key)
        if not isinstance(vals, list):
            continue
        parts = [f"{names[j] if j < len(names) else f'input {j + 1}'} {v}" for j, v in enumerate(vals)]
        total = k.get(f"{key}_total", sum(v for v in vals if isinstance(v, int)))
        out.append(f"{label}: {', '.join(parts)} leaves ({total} in all)")
    return out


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
    rows.append(_model_row(subject))
    if m is not None:
        rows.append(("States / flat outputs / input", esc(f"x = ({', '.join(m.state_names)}), z = ({', '.join(m.flat_names)}), "
                                                         f"u = {m.input_name}, flat input v")))
        maps = subject.cert.get("system", {}).get("maps", {}) if isinstance(subject.cert.get("system"), Mapping) else {}
        if maps.get("phi_u"):
            rows.append(("phi_u(z, v)", f"<code>{esc(maps['phi_u'])}</code>"))
        rows += _parameter_rows(subject)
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
    rows.append(("Network", _network_html(subject, an.facts)))
    return _summary_rest(subject, an, rows)


def _summary_rest(subject: Subject, an: Analysis, rows: list[tuple[str, str]]) -> str:
    net = subject.network
    g = subject.gain
    if g is not None:
        rows.append(("Gain", _gain_html(subject, g, f"<br>K = {esc(fmt([str(v) for v in subject.cert.get('K', [])]))}, "
                                                   f"κ = {esc(subject.cert.get('kappa'))}")))
    if subject.epsilon is not None and net is not None:
        erow = _epsilon_html(subject)
        if subject.bound is not None:
            erow += f"<br>tightened constraint |N| ≤ u_bar/u_scale − ε = {esc(fmt(subject.bound, 10))}"
        rows.append(("Error bound ε", erow))
    if subject.level is not None:
        act = subject.summary.get("active_piece")
        rows.append(("Level", _level_html(subject, an, ": E(P, c) = {z : z'Pz ≤ c} ⊂ Z_K ∩ Z_w", "the point ",
                                          "<br>attained on: " + esc(_active(act)) if isinstance(act, Mapping) else "")))
    return _summary_table(subject, rows)


def _gain_html(subject: Subject, g: Any, K_html: str) -> str:
    """The summary's gain row: name, kind and objective, ``K_html`` (K and kappa), P and the gain's notes."""
    gobj: Mapping[str, Any] = informational(subject.cert, "gain") or {}
    return (f"<code>{esc(g.name)}</code> ({esc(gobj.get('kind', g.kind))}"
            + (f"; {esc(gobj.get('objective'))}" if gobj.get("objective") else "") + ")"
            + K_html + "<br>P =" + matrix_html(subject.cert.get("P", []))
            + "".join(f"<br><span class='muted'>{esc(x)}</span>" for x in gobj.get("notes", []) or []))


def _model_row(subject: Subject) -> tuple[str, str]:
    m = subject.model
    return ("Model", esc(subject.model_name) + (f" (config <code>{esc(subject.config)}</code>)" if subject.config else "")
            + (f"<br><span class='muted'>{esc(m.description)}</span>" if m is not None and m.description else ""))


def _parameter_rows(subject: Subject) -> list[tuple[str, str]]:
    params = subject.cert.get("system", {}).get("parameters", {})
    return [("Parameters", esc(", ".join(f"{k} = {v}" for k, v in params.items())))] if params else []


def _level_html(subject: Subject, an: Analysis, claim: str, point: str, extra: str) -> str:
    """The summary's level row: the certified ``claim`` (raw HTML, after the level) or "not proven",
    the level's upper bound at its ``point`` (the witness), ``extra`` and the tightness ratio."""
    if subject.status == "verified":
        lrow = f"certified level c = <b>{esc(subject.level_exact)}</b>{claim}"
    else:
        lrow = (f"computed level c = <b>{esc(subject.level_exact)}</b>, <b>not proven</b> (the kernel finds the "
                f"certificate {esc(subject.status or 'unchecked')})")
    lu = subject.level_upper
    if lu is not None:
        lrow += (f"<br>upper bound {esc(lu.get('value'))} ({point}"
                 f"[{esc(', '.join(fmt(float(v), 8) for v in lu.get('point') or []))}] of the complement)")
    lrow += extra
    r = tightness(subject, an)
    if r is not None and an.ray is not None:
        lrow += (f"<br>tightness ratio level / exact-constraint limit (ray cast {fmt(an.ray.limit, 8)}) = "
                 f"<b>{r:.4f}</b>")
    return lrow


def _summary_table(subject: Subject, rows: list[tuple[str, str]]) -> str:
    """The summary section: ``rows``, then the kernel's status."""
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
def epsilon_section(subject: Subject, an: Analysis, *, section_id: str | None = None, title: str | None = None) -> str:
    """The HTML of the error-bound proof at a glance: the box tree's leaves, depths and widths
    (``section_id``, ``title``: of one input's section in a format-3 report)."""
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
    return _table_section("epsilon-proof", rows, section_id=section_id, title=title)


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
                     fmt([round(float(k), 6) for k in g.K]) if np.ndim(g.K) == 1 else
                     fmt([[round(float(k), 6) for k in row] for row in g.K])))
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
        rows.append(("claimed ε", f"{audit.get('claimed_epsilon_exact', audit.get('claimed_epsilon'))}: {str(audit['claim']).upper()} — {audit.get('reason')}"))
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


def page(title: str, body: Sequence[str], nav: Sequence[tuple[str, str]] | None = None) -> str:
    """The whole HTML page: inline CSS, navigation and the sections.

    Parameters
    ----------
    title
        The page title.
    body
        HTML sections in order (empty strings are left out).
    nav
        ``(anchor, label)`` links of the navigation bar; default: the sections of a format-2 report.

    Returns
    -------
    str
        A complete HTML document (no script, no external URL).
    """
    if nav is None:
        links = ('<nav><a href="#summary">Summary</a><a href="#figures">Figures</a><a href="#epsilon-proof">Error bound</a>'
                 '<a href="#tightness">Tightness</a><a href="#reproduce">Reproduce</a><a href="#versions">Versions</a></nav>')
    else:
        links = "<nav>" + "".join(f'<a href="#{esc(a)}">{esc(t)}</a>' for a, t in nav) + "</nav>"
    nav_html = links
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<title>{esc(title)}</title>\n<style>{CSS}</style>\n</head>\n<body>\n<h1>{esc(title)}</h1>\n{nav_html}\n"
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


# ------------------------------------------------------------------------------------------------
# Format 3: m inputs, one network per input (docs/multi_input.md)
# ------------------------------------------------------------------------------------------------
def _exact_beta(view: Subject) -> str:
    """beta = u_bar/u_scale - epsilon exactly (a decimal when it is one, else ``p/q``), from the
    certificate's strings."""
    from fractions import Fraction

    from verify.numeric.exact import exact_number

    try:
        q = (exact_number(view.cert.get("u_bar"), "u_bar", floats=True)
             / exact_number(view.cert.get("u_scale", 1), "u_scale", floats=True)
             - exact_number(view.cert.get("epsilon"), "epsilon", floats=True))
    except Exception:  # noqa: BLE001 - display only; the kernel has read these numbers
        return fmt(view.bound, 10)
    d = q.denominator
    while d % 2 == 0:
        d //= 2
    while d % 5 == 0:
        d //= 5
    if d == 1:
        from decimal import Decimal, localcontext

        with localcontext() as ctx:
            ctx.prec = 60
            return format(Decimal(q.numerator) / Decimal(q.denominator), "f").rstrip("0").rstrip(".") or "0"
    return f"{q.numerator}/{q.denominator}" if isinstance(q, Fraction) else str(q)


def _network_html(view: Subject, facts: Any, file: str | None = None) -> str:
    net = view.network
    assert net is not None
    layers = "-".join(map(str, net.layer_sizes))
    row = (f"inputs ({esc(', '.join(net.inputs))}), layers {esc(layers)} ({net.n_hidden} hidden neurons)"
           + (f", file <code>{esc(file)}</code>" if file else ""))
    if facts is not None:
        row += (f"<br>{facts.regions} full-dimensional activation regions in Z_w; stable neurons: {facts.stable_neurons} of "
                f"{facts.neurons} ({len(facts.stable_active)} always active{esc(_neuron_list(facts.stable_active))}, "
                f"{len(facts.stable_inactive)} dead{esc(_neuron_list(facts.stable_inactive))})"
                f"<br>exact Lipschitz constant (2-norm of the inputs): {esc(fmt(facts.lipschitz, 8))}; "
                f"output range over Z_w: [{esc(fmt(facts.vertex_min, 8))}, {esc(fmt(facts.vertex_max, 8))}]")
    return row


def _epsilon_html(view: Subject) -> str:
    net = view.network
    assert net is not None
    el = view.epsilon_lower
    row = (f"certified ε ≤ <b>{esc(view.epsilon_exact)}</b> (network output units)" if view.status == "verified"
           else f"ε = <b>{esc(view.epsilon_exact)}</b> (network output units), <b>not checked</b> (the kernel finds "
                f"the certificate {esc(view.status or 'unchecked')})")
    if el is not None:
        row += (f"<br>witness: error ≥ {esc(fmt(el.get('value'), 10))} at "
                f"({esc(', '.join(f'{nm} = {fmt(v, 8)}' for nm, v in zip(net.inputs, el.get('point') or [])))})")
        try:
            row += f"; ratio ε / witness = {float(view.epsilon) / float(el['value']):.5f}"  # type: ignore[arg-type]
        except (TypeError, ValueError, ZeroDivisionError, KeyError):
            pass
    return row


def _system_inputs(subject: Subject) -> list[Mapping[str, Any]]:
    s = subject.cert.get("system")
    ins = s.get("inputs") if isinstance(s, Mapping) else None
    return [i if isinstance(i, Mapping) else {} for i in ins] if isinstance(ins, list) else []


def _binding_cell(subject: Subject, an: Analysis, j: int) -> str:
    w = an.witness
    if w is None:
        return "—"
    if w.binding == j:
        return "<b>binds the level</b>"
    return f"margin {esc(fmt(w.margin[j], 4))}"


@_section_doc
def multi_summary_section(subject: Subject, an: Analysis) -> str:
    """The HTML of the summary of a format-3 certificate: model, inputs, workspace, gain, the common level."""
    rows: list[tuple[str, str]] = []
    m = subject.model
    names = [c.name for c in subject.constraints]
    rows.append(_model_row(subject))
    if m is not None:
        rows.append(("States / flat outputs / inputs", esc(
            f"x = ({', '.join(m.state_names)}), z = ({', '.join(m.flat_names)}), u = ({', '.join(names)}), "
            f"flat inputs ({', '.join(m.flat_inputs)}), relative degrees {list(m.relative_degrees)}")))
        rows += _parameter_rows(subject)
    rows.append(("Inputs", f"{len(names)}: " + ", ".join(f'<a href="#input-{esc(_slug(c))}">{esc(c.name)}</a>'
                                                          for c in subject.constraints)
                 + " (one network per input; see the table below)"))
    ws = subject.cert.get("workspace", {})
    net0 = subject.constraints[0].subject.network
    assert net0 is not None
    rows.append(("Workspace Z_w (shared)", esc(", ".join(f"{nm} ∈ [{a}, {b}]" for nm, a, b in
                                                           zip(net0.inputs, ws.get("lower", []), ws.get("upper", []))))))
    g = subject.gain
    if g is not None:
        rows.append(("Gain", _gain_html(subject, g, "<br>K (v = Kz, one row per flat input) ="
                                        + matrix_html(subject.cert.get("K", [])) + f"κ = {esc(subject.cert.get('kappa'))}")))
    if subject.level is not None:
        claim = "E(P, c) = {z : z'Pz ≤ c} ⊂ Z_w ∩ " + " ∩ ".join(f"{{|N_{n}(Tz)| ≤ β_{n}}}" for n in names)
        w = an.witness
        binding = ""
        if w is not None:
            if w.binding is not None:
                c = subject.constraints[w.binding]
                binding = (f"<br>binding input: <b>{esc(c.name)}</b> (|N_{esc(c.name)}(Tz*)| = "
                           f"{esc(fmt(w.network[w.binding], 10))} ≥ β = {esc(fmt(c.bound, 10))})")
            else:
                binding = f"<br>binding: the workspace face {esc(w.face)}"
        rows.append(("Level", _level_html(subject, an, f" (common to every input): {esc(claim)}", "the witness z* = ",
                                          binding)))
    return _summary_table(subject, rows)


def _slug(c: Any) -> str:
    from verify.report.data import slug

    return slug(c.name, c.index)


def _per_input_levels(c: Any) -> tuple[Any, Any]:
    info = c.info
    return info.get("level_qp"), info.get("level_miqp")


@_section_doc
def inputs_section(subject: Subject, an: Analysis) -> str:
    """The HTML of the table of a format-3 certificate's inputs: bounds, networks, epsilon_j, beta_j,
    the level of each input alone and which one binds."""
    k = an.kernel or {}
    eps_leaves = k.get("epsilon_leaves") if isinstance(k.get("epsilon_leaves"), list) else None
    inc_leaves = k.get("inclusion_leaves") if isinstance(k.get("inclusion_leaves"), list) else None
    rows = []
    for c in subject.constraints:
        v = c.subject
        net = v.network
        assert net is not None
        facts = an.inputs[c.index].facts if an.inputs else None
        lq, _ = _per_input_levels(c)
        w = an.witness
        rows.append((f'<a href="#input-{esc(_slug(c))}">{esc(c.name)}</a>', esc(v.cert.get("u_bar")), esc(v.cert.get("u_scale", 1)),
                     esc("-".join(map(str, net.layer_sizes))), esc(facts.regions if facts is not None else c.info.get("regions", "—")),
                     esc(v.epsilon_exact), esc(_exact_beta(v)), esc(fmt(lq, 8)),
                     esc(fmt(w.network[c.index], 8)) if w is not None else "—", _binding_cell(subject, an, c.index),
                     esc(eps_leaves[c.index]) if eps_leaves and c.index < len(eps_leaves) else "—",
                     esc(inc_leaves[c.index]) if inc_leaves and c.index < len(inc_leaves) else "—"))
    intro = ("<p>One ReLU network N_j per input approximates phi_u_j / u_scale_j on the shared workspace, with its own "
             "certified error bound ε_j and tightened bound β_j = u_bar_j/u_scale_j − ε_j. The certified set is the "
             "intersection of the per-input sets, so the level is the least of the per-input levels (the level of each "
             "input alone: per-region QPs at certification, from the certificate's summary, not checked by the kernel); "
             "the binding input is the one whose bound the witness z* of the level reaches.</p>")
    return _section("inputs", "Inputs", intro + table(rows, ["input", "u_bar", "u_scale", "network", "regions", "ε",
                                                               "β = u_bar/u_scale − ε", "level of this input alone",
                                                               "|N(Tz*)| at the witness", "at the witness",
                                                               "ε leaves", "inclusion leaves"], raw=True))


def input_section(subject: Subject, an: Analysis, c: Any, figures: Sequence[str] = ()) -> str:
    """The HTML of one input of a format-3 certificate: its map, bound, network, epsilon with its
    witness, beta, the level of this input alone, its margin at the witness, its proof trees and
    its figures (``figures``: their HTML, in order).

    Parameters
    ----------
    subject, an
        The certificate's subject and analysis.
    c
        The input (:class:`verify.report.data.InputView`).
    figures
        The HTML of the input's figures.

    Returns
    -------
    str
        A ``<section>`` element.
    """
    v = c.subject
    an_j = an.inputs[c.index] if an.inputs else Analysis()
    sysin = _system_inputs(subject)
    spec = sysin[c.index] if c.index < len(sysin) else {}
    rows: list[tuple[str, str]] = []
    if spec.get("phi_u"):
        rows.append((f"{esc(c.name)} = phi_u(z, v)", f"<code>{esc(spec['phi_u'])}</code>"))
    info_sys = informational(subject.cert, "system") or {}
    files: Any = info_sys.get("networks") if isinstance(info_sys.get("networks"), list) else []
    bound = (f"|{c.name}| ≤ u_bar = {v.cert.get('u_bar')}, u_scale = {v.cert.get('u_scale', 1)}"
             + (f", u_e = {spec.get('u_e')}" if spec.get("u_e") is not None else "")
             + " (the network approximates phi_u / u_scale)")
    rows.append(("Input bound", esc(bound)))
    file = str(files[c.index]) if isinstance(files, list) and c.index < len(files) else None
    rows.append(("Network", _network_html(v, an_j.facts, file)))
    rows.append(("Error bound ε", _epsilon_html(v)))
    beta = f"|N(Tz)| ≤ β = u_bar/u_scale − ε = <b>{esc(_exact_beta(v))}</b> ({esc(fmt(v.bound, 10))})"
    rows.append(("Tightened bound β", beta))
    lq, lm = _per_input_levels(c)
    if lq is not None or lm is not None:
        rows.append(("Level of this input alone", esc(f"{fmt(lq, 10)} (per-region QPs), {fmt(lm, 10)} (MIQP), at "
                                                     "certification (informational, not checked); the common level is "
                                                     f"the least over the inputs: {subject.level_exact}")))
    w = an.witness
    if w is not None:
        state = ("<b>binds the level</b>: the witness reaches this input's bound" if w.binding == c.index
                 else "does not bind: the witness lies inside this input's bound")
        at = f"|N(Tz*)| = {esc(fmt(w.network[c.index], 10))}, β − |N(Tz*)| = {esc(fmt(w.margin[c.index], 6))}: {state}"
        rows.append(("At the witness z*", at))
    act = c.info.get("active_piece")
    if isinstance(act, Mapping):
        rows.append(("Level of this input attained on", esc(_active(act))))
    k = an.kernel or {}
    trees = []
    for key, label in (("epsilon_leaves", "epsilon box tree"), ("inclusion_leaves", "inclusion tree")):
        vals = k.get(key)
        if isinstance(vals, list) and c.index < len(vals):
            trees.append(f"{label}: {vals[c.index]} leaves")
    if trees:
        rows.append(("Proof (checked by the kernel)", esc(", ".join(trees))))
    sl = _slug(c)
    eps = epsilon_section(v, an_j, section_id=f"epsilon-proof-{sl}", title=f"The error-bound proof of {c.name} at a glance")
    eps = eps.replace("<h2>", "<h3>").replace("</h2>", "</h3>")
    return _section(f"input-{sl}", f"Input {esc(c.name)}", table(rows, raw=True) + "\n".join(figures) + eps)


@_section_doc
def multi_tightness_section(subject: Subject, an: Analysis) -> str:
    """The HTML of the tightness section of a format-3 certificate: the limit of every input."""
    r = an.ray
    if r is None or subject.level is None:
        why = an.skipped.get("ray")
        return _section("tightness", "Tightness", '<p class="muted">Not computed' + (f": {esc(why)}" if why else "")
                        + "</p>") if subject.gain is not None else ""
    ratio = tightness(subject, an)
    rows = [("certified level", subject.level_exact or fmt(subject.level))]
    for name, lim, pt in getattr(r, "per_input", ()):
        rows.append((f"exact-constraint limit of {name} alone (ray cast)",
                     f"{fmt(lim, 10)}" + (f" at z = {fmt(pt.tolist(), 8)}" if pt is not None else " (no crossing)")))
    rows += [
        ("exact-constraint limit, every input (an upper estimate)", (f"{fmt(r.limit, 10)} ({r.directions} directions, "
                                                                   f"{r.crossings} crossings, refined: {r.refined})")),
        ("tightness ratio level / limit", "—" if ratio is None else f"{ratio:.5f} (a lower estimate of the true ratio)"),
    ]
    return _section("tightness", "Tightness",
                    "<p>How much of the exact constraints |phi_u_j(z, Kz)| ≤ u_bar_j the certified ellipsoid uses: the "
                    "level against the largest level for which E(P, c) satisfies all of them (by ray casting on every "
                    "phi_u_j, no network, no workspace).</p>" + table(rows))


@_section_doc
def multi_invariance_section(subject: Subject, an: Analysis) -> str:
    """The HTML of the invariance summary of a format-3 certificate (from the drawn trajectories)."""
    tr = an.trajectories
    if tr is None:
        why = an.skipped.get("trajectories")
        return _section("invariance-summary", "Invariance simulation",
                        f'<p class="muted">Not run: {esc(why)}</p>') if why else ""
    U = tr.u if tr.u.ndim == 3 else tr.u[:, :, None]
    later = tr.t > 0  # at t = 0 both ratios are 1 by construction (the states start on the boundary)
    decay = float(np.max(tr.V[later] / (tr.V[0][None, :] * np.exp(-tr.kappa * tr.t[later])[:, None])))
    rows = [("initial states", f"{tr.x.shape[1]} on the boundary of X_K, integrated nonlinearly over {tr.t[-1]:g} s"),
            ("worst decay ratio max V(t) / (V(0) e^(−κt)), t > 0", fmt(decay, 8) + " (≤ 1 expected)"),
            ("max V_x(x(t)) / level, t > 0", fmt(float(np.max(tr.V[later])) / tr.level, 8) + " (≤ 1 expected)")]
    for c in subject.constraints:
        j = c.index
        if j < U.shape[2]:
            rows.append((f"worst input ratio max |{c.name}(t)| / u_bar", fmt(float(np.max(np.abs(U[:, :, j]))) / c.subject.u_bar, 8)
                         + " (≤ 1 expected)"))
    return _section("invariance-summary", "Invariance simulation",
                    "<p>The true nonlinear closed loop under μ_K (every input u_j = phi_u_j(z, Kz)) from the states drawn "
                    "in the invariance figure (a consistency check of the maps and the level, not a proof).</p>"
                    + table(rows))


def multi_nav(subject: Subject) -> list[tuple[str, str]]:
    """The navigation links of a format-3 report."""
    return ([("summary", "Summary"), ("inputs", "Inputs")]
            + [(f"input-{_slug(c)}", f"Input {c.name}") for c in subject.constraints]
            + [("figures", "Figures"), ("tightness", "Tightness"), ("reproduce", "Reproduce"), ("versions", "Versions")])
