"""The certify defaults have one home, :mod:`verify.numeric.defaults`: the epsilon target ratio
(``EPSILON_TARGET_RATIO``, re-exported by :mod:`verify.epsilon.certify`), the error search's
box budget (``ERROR_SEARCH_MAX_BOXES``, by :mod:`verify.epsilon.search`), the second pass's budgets of
work (``SECOND_PASS_ERROR_BOXES``, ``SECOND_PASS_ERROR_NODES``) and the direct route's box budget
(``DIRECT_MAX_BOXES``, by :mod:`verify.direct.fixed`). Every other default is the
same object, imported:
the identity checks (``is``) fail on a second literal even of the same value, the source scan on a
literal default or keyword anywhere in ``verify/``.
"""

from __future__ import annotations

import ast
import inspect
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TypeGuard

import pytest

import verify.api
from verify.audit import claim as audit_claim
from verify.audit import run as audit_run
from verify.certify import multi, outcome, pipeline
from verify.cli import app
from verify.cli.app import build_parser, main
from verify.direct import fixed
from verify.direct import search as direct_search
from verify.epsilon import certify as eps_certify
from verify.epsilon import search as eps_search
from verify.errors import InputError

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "verify"
NETWORK = ROOT / "models" / "quad1d" / "network.json"

RATIO = eps_certify.EPSILON_TARGET_RATIO
SEARCH_BOXES = eps_search.ERROR_SEARCH_MAX_BOXES
DIRECT_BOXES = fixed.DIRECT_MAX_BOXES

#: name -> (the defining module, relative to verify/, and the value it has today)
HOMES = {
    "EPSILON_TARGET_RATIO": ("numeric/defaults.py", 1.01),
    "ERROR_SEARCH_MAX_BOXES": ("numeric/defaults.py", 5000),
    "DIRECT_MAX_BOXES": ("numeric/defaults.py", 400_000),
    "SECOND_PASS_ERROR_BOXES": ("numeric/defaults.py", 400),
    "SECOND_PASS_ERROR_NODES": ("numeric/defaults.py", 4000),
    "SECOND_PASS_ERROR_SECONDS": ("numeric/defaults.py", 300.0),
    "AUDIT_EPSILON_SECONDS": ("numeric/defaults.py", 120.0),
}
#: keyword and parameter names that take one of these defaults
KEYWORDS = {"target_ratio", "epsilon_target_ratio", "max_boxes"}  # (max_nodes also names the inclusion proof's own budget)
#: a module-level name ending like one of these holds one of the defaults
SUFFIXES = ("TARGET_RATIO", "SEARCH_BOXES", "SEARCH_MAX_BOXES", "DIRECT_MAX_BOXES", "PASS_ERROR_BOXES", "PASS_ERROR_NODES",
            "PASS_ERROR_SECONDS", "EPSILON_SECONDS")


def default(fn: Callable[..., Any], name: str) -> Any:
    """The default of parameter ``name`` of ``fn``."""
    return inspect.signature(fn).parameters[name].default


def test_the_homes_hold_the_values() -> None:
    """The one definitions (a change of value is deliberate: update HOMES with it)."""
    from verify.numeric import defaults

    for name, (_, expected) in HOMES.items():
        value = getattr(defaults, name)
        assert value == expected and type(value) is type(expected)


@pytest.mark.parametrize("fn", [verify.api.certify, pipeline.certify_model, pipeline.certify_objects,
                                multi.certify_multi], ids=lambda f: f"{f.__module__}.{f.__name__}")
def test_api_and_pipelines_take_the_target_ratio(fn: Callable[..., Any]) -> None:
    assert default(fn, "epsilon_target_ratio") is RATIO


def test_stage_defaults_are_the_constants() -> None:
    assert default(eps_certify.certify_epsilon, "target_ratio") is RATIO
    assert default(eps_search.search_error_counterexample, "max_boxes") is SEARCH_BOXES
    assert default(fixed.certify_direct, "max_boxes") is DIRECT_BOXES
    assert default(direct_search.direct_level, "max_boxes") is DIRECT_BOXES


def test_old_names_are_re_exports() -> None:
    import verify.audit
    import verify.direct

    assert audit_run.EPSILON_TARGET_RATIO is RATIO and verify.audit.EPSILON_TARGET_RATIO is RATIO
    assert app.EPSILON_TARGET_RATIO is RATIO
    assert audit_claim.ERROR_SEARCH_MAX_BOXES is SEARCH_BOXES and verify.audit.ERROR_SEARCH_MAX_BOXES is SEARCH_BOXES
    assert app.DIRECT_MAX_BOXES is DIRECT_BOXES and verify.direct.DIRECT_MAX_BOXES is DIRECT_BOXES


def test_second_pass_stops_at_the_work_budget(monkeypatch: pytest.MonkeyPatch) -> None:
    """The second pass's error search gets the budgets of work (boxes, MILP nodes) and the clock only
    as a guard, so that the certificate does not depend on the machine's speed."""
    from verify.numeric import defaults

    seen: dict[str, Any] = {}

    class Stop(Exception):
        pass

    def fake(model: Any, net: Any, claimed: Any, **kw: Any) -> Any:
        seen.update(kw)
        raise Stop

    def inclusion(problem: Any, level: Any, **kw: Any) -> Any:
        class R:
            status = "verified"

            def to_dict(self) -> dict[str, Any]:
                return {"status": "verified"}
        return R()

    import verify.epsilon
    import verify.level.inclusion

    monkeypatch.setattr(verify.epsilon, "search_error_counterexample", fake)
    monkeypatch.setattr(verify.level.inclusion, "search_inclusion_counterexample", inclusion)
    with pytest.raises(Stop):
        outcome.second_pass(None, None, None, 0.1, "1", time_limit=None, progress=None, timings={}, lines=[], into={})
    assert seen["max_boxes"] is defaults.SECOND_PASS_ERROR_BOXES
    assert seen["max_nodes"] is defaults.SECOND_PASS_ERROR_NODES
    assert seen["time_limit"] is defaults.SECOND_PASS_ERROR_SECONDS


def test_cli_certify_passes_the_constant(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    seen: dict[str, Any] = {}

    def fake(model: str, **kw: Any) -> Any:
        seen.update(kw)
        raise InputError("stop here")

    monkeypatch.setattr(pipeline, "certify_model", fake)
    assert main(["certify", "quad1d"]) == 2
    assert "stop here" in capsys.readouterr().err
    assert seen["epsilon_target_ratio"] is RATIO


def test_audit_refines_to_the_constant(monkeypatch: pytest.MonkeyPatch) -> None:
    seen: dict[str, Any] = {}

    def fake(model: Any, net: Any, **kw: Any) -> Any:
        seen.update(kw)
        raise InputError("stop here")

    import verify.epsilon

    monkeypatch.setattr(verify.epsilon, "certify_epsilon", fake)  # audit_network imports it from there
    with pytest.raises(InputError, match="stop here"):
        audit_run.audit_network(NETWORK, "quad1d")
    assert seen["target_ratio"] is RATIO


def test_cli_help_shows_the_constants(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(["certify", "--help"])
    assert exc.value.code == 0
    text = " ".join(capsys.readouterr().out.split())  # argparse wraps lines
    assert f"(default {DIRECT_BOXES});" in text and f"(default {RATIO};" in text


def _help_names(tree: ast.AST, flag: str) -> set[str]:
    """The names formatted into the f-string help of ``add_argument(flag, ...)`` calls."""
    names: set[str] = set()
    for node in ast.walk(tree):
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "add_argument"
                and node.args and isinstance(node.args[0], ast.Constant) and node.args[0].value == flag):
            for kw in node.keywords:
                if kw.arg == "help":
                    names |= {v.value.id for v in ast.walk(kw.value)
                              if isinstance(v, ast.FormattedValue) and isinstance(v.value, ast.Name)}
    return names


def test_cli_help_texts_format_the_constants() -> None:
    tree = ast.parse((PACKAGE / "cli" / "app.py").read_text(encoding="utf-8"))
    assert "DIRECT_MAX_BOXES" in _help_names(tree, "--max-boxes")
    assert "EPSILON_TARGET_RATIO" in _help_names(tree, "--epsilon-target-ratio")


def _literal(node: ast.AST | None) -> TypeGuard[ast.Constant]:
    return (isinstance(node, ast.Constant) and isinstance(node.value, (int, float))
            and not isinstance(node.value, bool))


def _literal_defaults(path: Path, root: Path = PACKAGE) -> Iterator[str]:
    """Where ``path`` (under ``root``) writes one of the defaults as a number: a literal default of a
    parameter named in :data:`KEYWORDS`, a call keyword of those names given a home's value, or a
    literal assigned to a name ending like :data:`SUFFIXES` outside its home."""
    values = {v for _, v in HOMES.values()}
    rel = path.relative_to(root).as_posix()
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            a = node.args
            pos = [*a.posonlyargs, *a.args]
            pairs = [*zip(pos[len(pos) - len(a.defaults):], a.defaults), *zip(a.kwonlyargs, a.kw_defaults)]
            for arg, value in pairs:
                if arg.arg in KEYWORDS and _literal(value):
                    yield f"{rel}:{node.lineno}: parameter {arg.arg} = {ast.unparse(value)}"
        elif isinstance(node, ast.Call):
            for kw in node.keywords:
                if kw.arg in KEYWORDS and _literal(kw.value) and kw.value.value in values:
                    yield f"{rel}:{node.lineno}: keyword {kw.arg}={ast.unparse(kw.value)}"
        elif isinstance(node, (ast.Assign, ast.AnnAssign)) and _literal(node.value):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for t in targets:
                if (isinstance(t, ast.Name) and t.id.endswith(SUFFIXES)
                        and HOMES.get(t.id, ("", None))[0] != rel):
                    yield f"{rel}:{node.lineno}: {t.id} = {ast.unparse(node.value)}"


def test_no_second_literal_in_the_package() -> None:
    found = [hit for path in sorted(PACKAGE.rglob("*.py")) for hit in _literal_defaults(path)]
    assert found == [], "defaults written as literals (import the one constant instead):\n" + "\n".join(found)


def test_the_scan_finds_literals(tmp_path: Path) -> None:
    """The scan itself catches each way of writing a second literal (so that it cannot pass vacuously)."""
    fake = tmp_path / "verify"
    (fake / "cli").mkdir(parents=True)
    (fake / "cli" / "x.py").write_text(
        "EPSILON_TARGET_RATIO = 1.01\n"
        "ERROR_SEARCH_BOXES: int = 5000\n"
        "def f(*, epsilon_target_ratio: float = 1.02, max_boxes=7): pass\n"
        "g(target_ratio=1.01)\n"
        "g(max_boxes=3)\n"
        "ERROR_SEARCH_MAX_BOXES = 5000\n"
        "DIRECT_MAX_BOXES = 400000\n"
        "OK = 1.01\n"
        "def h(target_ratio=RATIO, max_boxes=None): pass\n"
        "SECOND_PASS_ERROR_NODES = 4000\n"
        "AUDIT_EPSILON_SECONDS = 120.0\n", encoding="utf-8")
    hits = list(_literal_defaults(fake / "cli" / "x.py", fake))
    assert len(hits) == 9, hits
    assert any("SECOND_PASS_ERROR_NODES" in h for h in hits) and any("AUDIT_EPSILON_SECONDS" in h for h in hits)
    assert any("ERROR_SEARCH_MAX_BOXES" in h for h in hits) and any("DIRECT_MAX_BOXES" in h for h in hits)
    assert any("EPSILON_TARGET_RATIO" in h for h in hits) and any("ERROR_SEARCH_BOXES" in h for h in hits)
    assert any("epsilon_target_ratio = 1.02" in h for h in hits) and any("max_boxes = 7" in h for h in hits)
    assert any("keyword target_ratio=1.01" in h for h in hits)
    # the homes themselves may hold their literal
    (fake / "numeric").mkdir()
    (fake / "numeric" / "defaults.py").write_text("ERROR_SEARCH_MAX_BOXES = 5000\n", encoding="utf-8")
    assert list(_literal_defaults(fake / "numeric" / "defaults.py", fake)) == []


def test_the_command_line_builds_its_help_without_loading_the_stages() -> None:
    """The help texts show the defaults without importing the stages (scipy made `verify --version`
    twice as slow when the direct route was imported for its box budget)."""
    import subprocess
    import sys

    code = ("import sys; from verify.cli.app import build_parser; build_parser(); "
            "print(sorted(m for m in ('verify.direct', 'verify.epsilon', 'scipy') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]", out.stdout
