"""The trusted kernel stands apart: importing it loads no other module of the toolkit and no
numeric or solver library, and its source imports only the standard library and python-flint."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
KERNEL = ROOT / "verify" / "check"
HEAVY = ("numpy", "scipy", "pyomo", "highspy", "torch", "casadi", "matplotlib", "clarabel", "onnx")


def test_import_verify_check_loads_nothing_else() -> None:
    code = ("import sys, json, verify.check; "
            "print(json.dumps(sorted(m for m in sys.modules if m.startswith('verify') or m.split('.')[0] in %r)))" % (HEAVY,))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    loaded = json.loads(out.stdout)
    assert all(m == "verify" or m.startswith("verify.check") for m in loaded), loaded
    assert not any(m.split(".")[0] in HEAVY for m in loaded), loaded


def test_kernel_sources_import_only_stdlib_and_flint() -> None:
    allowed = set(sys.stdlib_module_names) | {"flint"}
    for path in sorted(KERNEL.glob("*.py")):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:  # relative: must stay inside verify.check
                    assert node.level == 1, f"{path.name}: relative import leaves verify.check"
                    continue
                names = [node.module or ""]
            else:
                continue
            for name in names:
                assert name.split(".")[0] in allowed, f"{path.name} imports {name}"
