"""The tutorials of docs/tutorials run as tests, so the documentation cannot rot.

Each tutorial is executed in order in a fresh temporary directory, in one namespace:

* ```` ```{code-block} LANG```` blocks with a ``:caption: PATH`` option write their text to ``PATH``
  (the files the tutorial asks the reader to create);
* ```` ```python```` blocks are executed;
* ```` ```console```` blocks: each line ``$ verify ...`` is run in process through
  :func:`verify.cli.app.main` (``# exit N`` at its end states the expected exit code, default 0);
  the lines after it are the output the tutorial shows, and each one's text up to its first digit
  must appear in the actual output (numbers may differ across machines and library versions, the
  wording and the verdicts may not);
* ```` ```bash```` blocks: every line that is not blank or a comment is such a command.

A block whose info string contains ``notest`` is skipped (only for code that cannot run here).
``models/`` and ``bench/`` of the checkout are linked into the directory, as a reader working from
the checkout has them.
"""

from __future__ import annotations

import re
import shlex
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from verify.cli.app import main

ROOT = Path(__file__).resolve().parents[2]
TUTORIALS = ROOT / "docs" / "tutorials"
FENCE = re.compile(r"^(`{3,})\s*(.*)$")
EXIT = re.compile(r"#\s*exit\s+(\d+)\s*$")
#: shown output lines whose stable text (before the first digit) is shorter are not compared
MIN_PREFIX = 8


@dataclass(frozen=True)
class Block:
    """One fenced block of a Markdown page.

    Attributes
    ----------
    lang : str
        The language (``python``, ``console``, ...; for a ``{code-block}`` directive its argument).
    words : tuple of str
        The rest of the info string (e.g. ``("notest",)``).
    options : dict of str to str
        A directive's ``:name: value`` options.
    text : str
        The block's content.
    line : int
        The 1-based line of the opening fence.
    """

    lang: str
    words: tuple[str, ...]
    options: dict[str, str]
    text: str
    line: int


def blocks(markdown: str) -> list[Block]:
    """The fenced blocks of ``markdown`` in order (not nested ones).

    Parameters
    ----------
    markdown : str
        The page's text.

    Returns
    -------
    list of Block
        One entry per top-level fenced block.
    """
    out: list[Block] = []
    lines = markdown.splitlines()
    i = 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        fence, info = m.group(1), m.group(2).split()
        start = i + 1
        j = start
        while j < len(lines) and not (lines[j].startswith(fence) and lines[j].strip() == fence):
            j += 1
        if j == len(lines):
            raise ValueError(f"line {i + 1}: fence {fence} not closed")
        body = lines[start:j]
        lang, words = (info[0], tuple(info[1:])) if info else ("", ())
        options: dict[str, str] = {}
        if lang.startswith("{"):
            lang, words = (words[0], words[1:]) if words else ("", ())
            while body and body[0].startswith(":"):
                key, _, value = body[0][1:].partition(":")
                options[key.strip()] = value.strip()
                body = body[1:]
            if body and not body[0].strip():
                body = body[1:]
        out.append(Block(lang, words, options, "\n".join(body) + "\n", i + 1))
        i = j + 1
    return out


@dataclass(frozen=True)
class Command:
    """A ``verify`` command of a console or bash block and the output shown under it.

    Attributes
    ----------
    argv : list of str
        The arguments after ``verify``.
    exit_code : int
        The exit code the tutorial states (``# exit N``), 0 if none.
    shown : tuple of str
        The output lines shown after the command (console blocks).
    line : int
        The line of the block in the page.
    """

    argv: list[str]
    exit_code: int
    shown: tuple[str, ...]
    line: int


def commands(block: Block) -> list[Command]:
    """The commands of a ``console`` or ``bash`` block.

    Parameters
    ----------
    block : Block
        A console (``$ `` prompts, output lines after each) or bash (one command a line) block.

    Returns
    -------
    list of Command
        Its commands in order.

    Raises
    ------
    ValueError
        A command that does not start with ``verify`` (it could not be run by this test).
    """
    out: list[Command] = []
    cmd: str | None = None
    shown: list[str] = []

    def flush() -> None:
        if cmd is None:
            return
        m = EXIT.search(cmd)
        words = shlex.split(cmd, comments=True)
        if not words or words[0] != "verify":
            raise ValueError(f"line {block.line}: {cmd!r} is not a verify command")
        out.append(Command(words[1:], int(m.group(1)) if m else 0, tuple(shown), block.line))

    for raw in block.text.splitlines():
        if block.lang == "console":
            if raw.startswith("$ "):
                flush()
                cmd, shown = raw[2:], []
            elif cmd is not None and raw.strip():
                shown.append(raw)
        elif raw.strip() and not raw.lstrip().startswith("#"):
            flush()
            cmd, shown = raw.strip(), []
    flush()
    return out


def stable_text(line: str) -> str:
    """The part of a shown output line that must appear verbatim: its text before the first digit."""
    return re.split(r"\d", line, maxsplit=1)[0].strip()


def run_command(c: Command, capsys: Any) -> tuple[int, str]:
    """Run ``verify ARGS`` in process; returns the exit code and stdout + stderr."""
    capsys.readouterr()
    try:
        code = main(c.argv)
    except SystemExit as exc:  # argparse's own exits
        code = exc.code if isinstance(exc.code, int) else 2
    out = capsys.readouterr()
    return code, out.out + out.err


def run_tutorial(path: Path, capsys: Any) -> dict[str, int]:
    """Execute the tutorial at ``path`` in the current directory; returns counts per kind."""
    counts = {"file": 0, "python": 0, "command": 0}
    namespace: dict[str, Any] = {"__name__": f"tutorial_{path.stem}"}
    for b in blocks(path.read_text()):
        where = f"{path.name}:{b.line}"
        if "notest" in b.words:
            continue
        if "caption" in b.options:
            target = Path(b.options["caption"])
            assert not target.is_absolute() and ".." not in target.parts, f"{where}: caption {target}"
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text(b.text)
            counts["file"] += 1
        elif b.lang == "python":
            exec(compile(b.text, where, "exec"), namespace)  # noqa: S102 - the tutorial's own code
            counts["python"] += 1
        elif b.lang in ("console", "bash"):
            for c in commands(b):
                code, text = run_command(c, capsys)
                assert code == c.exit_code, f"{where}: verify {' '.join(c.argv)} exited {code}, " \
                                            f"the tutorial says {c.exit_code}\n{text}"
                for shown in c.shown:
                    s = stable_text(shown)
                    if len(s) >= MIN_PREFIX:
                        assert s in text, f"{where}: shown output {s!r} not in the output of " \
                                          f"verify {' '.join(c.argv)}:\n{text}"
                counts["command"] += 1
    return counts


@pytest.fixture
def workdir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    for data in ("models", "bench"):  # read-only data the tutorials load, as in a checkout
        (tmp_path / data).symlink_to(ROOT / data, target_is_directory=True)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_own_system_tutorial_runs(workdir: Path, capsys: Any) -> None:
    counts = run_tutorial(TUTORIALS / "own_system.md", capsys)
    assert counts["file"] == 2 and counts["python"] >= 4 and counts["command"] >= 4
    assert (workdir / "my_pendulum" / "network.json").is_file()
    assert (workdir / "my_pendulum.json").is_file() and (workdir / "my_pendulum_api.json").is_file()


def test_pyomo_block_tutorial_runs(workdir: Path, capsys: Any) -> None:
    counts = run_tutorial(TUTORIALS / "pyomo_block.md", capsys)
    assert counts["python"] >= 5


# ---------------------------------------------------------------- the runner itself ----------
PAGE = """\
```{code-block} toml
:caption: sub/a.toml

x = 1
```

```python notest
raise RuntimeError("skipped")
```

```console
$ verify check missing.json   # exit 2
no such file
$ verify --help
usage: verify
```

```bash
# a comment
verify --help
```
"""


def test_blocks_and_commands_are_extracted() -> None:
    bs = blocks(PAGE)
    assert [(b.lang, b.words) for b in bs] == [("toml", ()), ("python", ("notest",)), ("console", ()), ("bash", ())]
    assert bs[0].options == {"caption": "sub/a.toml"} and bs[0].text == "x = 1\n"
    cs = commands(bs[2])
    assert [(c.argv, c.exit_code, c.shown) for c in cs] == [
        (["check", "missing.json"], 2, ("no such file",)), (["--help"], 0, ("usage: verify",))]
    assert [c.argv for c in commands(bs[3])] == [["--help"]]
    assert stable_text("epsilon certified <= 0.12 (witness 0.1)") == "epsilon certified <="


def test_runner_fails_on_a_wrong_exit_code_or_output(workdir: Path, capsys: Any) -> None:
    page = workdir / "page.md"
    page.write_text(PAGE)
    counts = run_tutorial(page, capsys)
    assert counts == {"file": 1, "python": 0, "command": 3}
    assert (workdir / "sub" / "a.toml").read_text() == "x = 1\n"
    page.write_text("```console\n$ verify check missing.json\n```\n")
    with pytest.raises(AssertionError, match="exited 2, the tutorial says 0"):
        run_tutorial(page, capsys)
    page.write_text("```console\n$ verify check missing.json   # exit 2\nthis text is not printed\n```\n")
    with pytest.raises(AssertionError, match="shown output"):
        run_tutorial(page, capsys)
    page.write_text("```bash\nls -l\n```\n")
    with pytest.raises(ValueError, match="not a verify command"):
        run_tutorial(page, capsys)
