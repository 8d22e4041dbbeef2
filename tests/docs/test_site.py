"""The documentation site: its Sphinx extension (docs/_ext/flatcert_docs.py), the API pages'
coverage of the packages, and (slow) the full ``sphinx-build -W`` of ``make docs``."""

from __future__ import annotations

import importlib
import importlib.util
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("sphinx")
pytest.importorskip("myst_parser")

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
#: the packages the API reference must cover (issue 15)
REQUIRED = ["verify", "verify.model", "verify.network", "verify.encoding", "verify.bounds", "verify.regions",
            "verify.level", "verify.epsilon", "verify.certify", "verify.check", "verify.control",
            "verify.parallel", "verify.gains"]


def _load(name: str, path: Path) -> Any:
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def ext() -> Any:
    return _load("flatcert_docs", DOCS / "_ext" / "flatcert_docs.py")


def test_cli_page_has_every_subcommand_help(ext: Any) -> None:
    from verify.cli.app import build_parser

    import os

    before = os.environ.get("COLUMNS")
    texts = ext.help_texts()
    assert os.environ.get("COLUMNS") == before
    names = [n for n, _, _ in texts]
    subs = [name for name, _, _ in ext.subcommands(build_parser())]
    assert names == ["verify"] + [f"verify {s}" for s in subs]
    assert {"certify", "check", "train", "level", "regions", "audit", "simulate", "report"} <= set(subs)
    for name, summary, text in texts:
        assert text.startswith(f"usage: {name}"), name
        assert name == "verify" or summary, f"{name} has no help summary"


def test_top_level_names_resolve_to_their_documented_place(ext: Any) -> None:
    assert ext.documented_targets("verify.FlatModel.define") == ["verify.model.FlatModel.define"]
    assert ext.documented_targets("verify.load_model") == ["verify.model.load_model"]
    assert ext.documented_targets("verify.certify") == ["verify.api.certify"]
    assert ext.documented_targets("verify.NetworkBlock")[:2] == ["verify.encoding.block.NetworkBlock",
                                                                "verify.encoding.NetworkBlock"]
    assert ext.documented_targets("verify.certify.pipeline.certify_objects") == ["verify.certify.certify_objects"]
    assert ext.documented_targets("numpy.ndarray") == []


def test_lazy_exports_are_materialised(ext: Any) -> None:
    mod = importlib.import_module("verify.certify")
    done = ext.materialize_exports(["verify.certify"])
    assert set(mod.__all__) <= set(vars(mod))
    assert all(vars(mod)[n] is getattr(mod, n) for n in done["verify.certify"])


def test_api_pages_cover_the_packages() -> None:
    documented = set()
    for page in (DOCS / "api").glob("*.md"):
        documented |= set(re.findall(r"\.\. automodule:: (\S+)", page.read_text()))
    assert set(REQUIRED) <= documented
    conf = (DOCS / "conf.py").read_text()
    for pkg in documented - {"verify"}:
        assert f'"{pkg}"' in conf, f"{pkg} missing from flatcert_api_packages in docs/conf.py"
    index = (DOCS / "api" / "index.md").read_text()
    assert {p.stem for p in (DOCS / "api").glob("verify*.md")} <= set(index.split())


@pytest.mark.slow
def test_sphinx_build_has_no_warnings(tmp_path: Path) -> None:
    """What ``make docs`` runs: every warning is an error."""
    run = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
                          str(DOCS), str(tmp_path / "html")], capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr[-4000:]
    assert (tmp_path / "html" / "certificate.schema.json").read_bytes() == \
        (DOCS / "schema" / "certificate.schema.json").read_bytes()
    assert "verify certify" in (tmp_path / "html" / "cli.html").read_text()
