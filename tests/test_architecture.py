"""The house reads as the pipeline and stays that way: the import contracts of pyproject.toml
(stage layers, the kernel's isolation, no cycles between sibling modules) hold, and every public
function, class and method has a docstring."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "verify"


def test_import_contracts_hold() -> None:
    lint = Path(sys.executable).parent / "lint-imports"
    out = subprocess.run([str(lint), "--config", str(ROOT / "pyproject.toml")], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stdout[-4000:] + out.stderr[-2000:]
    assert "broken" not in out.stdout.split("Contracts:")[-1].split("\n")[0] or " 0 broken" in out.stdout


def _undocumented(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    missing = []
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) and not node.name.startswith("_"):
            if ast.get_docstring(node) is None:
                missing.append(node.name)
            if isinstance(node, ast.ClassDef):
                for item in node.body:
                    if (isinstance(item, (ast.FunctionDef, ast.AsyncFunctionDef)) and not item.name.startswith("_")
                            and ast.get_docstring(item) is None
                            and not any(isinstance(d, ast.Name) and d.id in ("property", "cached_property")
                                        for d in item.decorator_list)):
                        missing.append(f"{node.name}.{item.name}")
    return missing


def test_every_public_name_is_documented() -> None:
    missing = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        names = _undocumented(path)
        if names:
            missing[str(path.relative_to(ROOT))] = names
    assert not missing, "undocumented public names: " + "; ".join(f"{k}: {', '.join(v)}" for k, v in missing.items())


def test_every_package_says_what_it_computes() -> None:
    for init in sorted(PACKAGE.rglob("__init__.py")):
        assert ast.get_docstring(ast.parse(init.read_text())), f"{init.relative_to(ROOT)} has no docstring"
