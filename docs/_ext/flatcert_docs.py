"""Sphinx extension of the flatcert documentation: pages generated from the code at build time,
so that they cannot drift from it.

``verify-cli``
    ``verify --help`` and every subcommand's help from :func:`verify.cli.app.build_parser`: one
    section per subcommand (in the parser's order), each with its one-line summary and its full
    help as a literal block, formatted at a fixed width of 100 columns.
``module-docstring``
    A module's docstring verbatim, as a literal block (for docstrings written as plain text with
    ASCII mathematics, such as the trusted kernel's statement of its claim, which reST would
    misread: ``|x|`` is a substitution reference there).

Two hooks support the API reference:

* the packages listed in the ``flatcert_api_packages`` option have their lazily imported names
  (PEP 562 ``__getattr__``) imported before autodoc runs, which otherwise lists only the names
  already in a module's namespace and skips the lazy ones without a word;
* a reference to a name of the top-level namespace (``verify.load_model``,
  ``verify.FlatModel.define``) that is not documented under that name resolves to where it is
  documented (``verify.model.load_model``), following :data:`verify._EXPORTS`.

Usage (MyST)::

    ```{verify-cli}
    ```

    ```{module-docstring} verify.check.kernel
    ```
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import os
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from docutils import nodes
from sphinx.addnodes import pending_xref
from sphinx.application import Sphinx
from sphinx.environment import BuildEnvironment
from sphinx.util.docutils import SphinxDirective

#: columns of the rendered help (argparse reads ``COLUMNS``)
WIDTH = 100


@contextmanager
def _columns(width: int) -> Iterator[None]:
    saved = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = str(width)
    try:
        yield
    finally:
        if saved is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = saved


def subcommands(parser: argparse.ArgumentParser) -> list[tuple[str, str, argparse.ArgumentParser]]:
    """``(name, summary, parser)`` of each subcommand of ``parser``, in the order they were added.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The top-level parser (``verify``).

    Returns
    -------
    list of tuple of (str, str, argparse.ArgumentParser)
        The subcommand's name, its ``help=`` summary (empty if none) and its parser.
    """
    out: list[tuple[str, str, argparse.ArgumentParser]] = []
    for action in parser._actions:  # argparse has no public accessor for subparsers
        if isinstance(action, argparse._SubParsersAction):
            summaries = {a.dest: a.help or "" for a in action._choices_actions}
            for name, sub in action.choices.items():
                out.append((name, summaries.get(name, ""), sub))
    return out


def help_texts(width: int = WIDTH) -> list[tuple[str, str, str]]:
    """``("verify", "", help)`` then ``(name, summary, help)`` for every subcommand.

    Parameters
    ----------
    width : int, optional
        Columns argparse formats to.

    Returns
    -------
    list of tuple of (str, str, str)
        The command's name, its one-line summary and its ``--help`` text.
    """
    from verify.cli.app import build_parser

    with _columns(width):
        parser = build_parser()
        out = [("verify", "", parser.format_help())]
        out += [(f"verify {name}", summary, sub.format_help()) for name, summary, sub in subcommands(parser)]
    return out


class VerifyCliDirective(SphinxDirective):
    """``verify-cli``: one section per command with its help text."""

    has_content = False

    def run(self) -> list[nodes.Node]:
        result: list[nodes.Node] = []
        for name, summary, text in help_texts():
            ident = nodes.make_id(name.replace(" ", "-"))
            section = nodes.section(ids=[ident], names=[nodes.fully_normalize_name(name)])
            section += nodes.title(text=name)
            if summary:
                section += nodes.paragraph(text=summary[0].upper() + summary[1:])
            block = nodes.literal_block(text.rstrip(), text.rstrip())
            block["language"] = "text"
            section += block
            self.state.document.note_implicit_target(section)
            result.append(section)
        return result


class ModuleDocstringDirective(SphinxDirective):
    """``module-docstring MODULE``: the module's docstring as a literal block."""

    required_arguments = 1
    has_content = False

    def run(self) -> list[nodes.Node]:
        name = self.arguments[0]
        doc = inspect.getdoc(importlib.import_module(name))
        if not doc:
            raise self.error(f"module-docstring: {name} has no docstring")
        block = nodes.literal_block(doc, doc)
        block["language"] = "text"
        return [block]


def materialize_exports(packages: list[str]) -> dict[str, list[str]]:
    """Import the lazily loaded names of each package's ``__all__`` into its namespace.

    Parameters
    ----------
    packages : list of str
        Dotted package names.

    Returns
    -------
    dict of str to list of str
        For each package, the names that were lazy (now in its namespace).
    """
    done: dict[str, list[str]] = {}
    for name in packages:
        mod = importlib.import_module(name)
        lazy = [n for n in getattr(mod, "__all__", ()) if n not in vars(mod)]
        for n in lazy:
            vars(mod)[n] = getattr(mod, n)
        done[name] = lazy
    return done


def documented_targets(target: str) -> list[str]:
    """Where a reference to a name of :mod:`verify` that is not documented under it may be documented.

    Parameters
    ----------
    target : str
        The reference's target, e.g. ``verify.FlatModel.define``.

    Returns
    -------
    list of str
        Candidate targets: for a name re-exported by :mod:`verify`, its defining module and then
        that module's parents (``verify.model.FlatModel.define``; for ``verify.NetworkBlock``:
        ``verify.encoding.block.NetworkBlock``, ``verify.encoding.NetworkBlock``); then, for any
        target, the target with module components before its last one or two parts dropped
        (``verify.certify.pipeline.certify_objects`` -> ``verify.certify.certify_objects``).
    """
    import verify

    head, _, rest = target.partition(".")
    name, _, tail = rest.partition(".")
    if head != "verify" or not name:
        return []
    exports: dict[str, str] = dict(getattr(verify, "_EXPORTS", {}))
    if not tail:  # verify.certify / verify.check called: the API functions (else: the subpackages)
        exports.update({k: ".api" for k in getattr(verify, "_CALLABLE", {})})
    module = exports.get(name)
    out: list[str] = []
    if module is not None:
        parts = ["verify", *module.strip(".").split(".")]
        suffix = name + (f".{tail}" if tail else "")
        out += [".".join(parts[:k] + [suffix]) for k in range(len(parts), 1, -1)]
    # a name of a stage's module re-exported by its package: verify.certify.pipeline.certify_objects
    # -> verify.certify.certify_objects (and Class.method likewise)
    parts = target.split(".")
    for keep in (1, 2):
        for j in range(len(parts) - keep - 1, 1, -1):
            out.append(".".join(parts[:j] + parts[-keep:]))
    return out


def _missing_reference(app: Sphinx, env: BuildEnvironment, node: pending_xref, contnode: nodes.TextElement) -> Any:
    if node.get("refdomain") != "py":
        return None
    domain = env.get_domain("py")
    for target in documented_targets(node.get("reftarget", "")):
        found = domain.resolve_xref(env, node["refdoc"], app.builder, node["reftype"], target, node, contnode)
        if found is not None:
            return found
    return None


def _builder_inited(app: Sphinx) -> None:
    materialize_exports(list(app.config.flatcert_api_packages))


def setup(app: Sphinx) -> dict[str, Any]:
    """Register the directives, the option and the hooks.

    Parameters
    ----------
    app : sphinx.application.Sphinx
        The Sphinx application.

    Returns
    -------
    dict
        Extension metadata (parallel-safe).
    """
    app.add_directive("verify-cli", VerifyCliDirective)
    app.add_directive("module-docstring", ModuleDocstringDirective)
    app.add_config_value("flatcert_api_packages", [], "env")
    app.connect("builder-inited", _builder_inited)
    app.connect("missing-reference", _missing_reference)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
