"""The README's Python block runs as written (in a temporary folder) and says what it claims:
the certificate it saves is the shipped ``proofs/quad1d.json``, byte for byte."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _python_blocks(text: str) -> list[str]:
    """The python blocks of the README's "Python API" section."""
    section = text.split("\n## Python API\n", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"^```python\n(.*?)^```", section, flags=re.S | re.M)


def test_readme_python_block_runs_and_reproduces_the_shipped_certificate(tmp_path: Path,
                                                                        monkeypatch: pytest.MonkeyPatch,
                                                                        capsys: pytest.CaptureFixture[str]) -> None:
    blocks = _python_blocks((ROOT / "README.md").read_text())
    assert blocks, "the README has no python block"
    # its paths are relative to the checkout: run from a copy of what it reads, write into tmp
    monkeypatch.chdir(tmp_path)
    os.symlink(ROOT / "models", tmp_path / "models")
    namespace: dict[str, object] = {}
    for code in blocks:
        exec(compile(code, "README.md", "exec"), namespace)  # noqa: S102 - the README's own code
    out = capsys.readouterr().out
    assert out.strip() == "verified 168269311011/100000000000 28769/12500000"  # what the README's comment says
    assert (tmp_path / "quad1d.json").read_bytes() == (ROOT / "proofs" / "quad1d.json").read_bytes()
