"""Live progress of the long commands, on stderr (issue 15, "Live progress").

The library takes progress *callbacks* and prints nothing; this module is the command line's side:
:class:`Progress` turns the callbacks into one bar per stage (stage name, fraction, counts where
known, elapsed time) and streams the stage lines of a command on stdout with :meth:`Progress.line`.

Where the bar goes is decided by the mode (:func:`set_progress_mode`, set by the command line from
``--progress`` / ``-q``) unless a :class:`Progress` is given ``enabled=`` explicitly:

``"auto"`` (default)
    shown when stderr is a terminal: a live multi-line display drawn by ``rich`` (imported only
    then, so ``verify --help`` and ``verify check`` pay nothing for it);
``"on"``
    shown even when stderr is not a terminal; there (a CI log, a file) each stage is written as
    plain, non-animated lines: one when the stage starts, at most one per
    :data:`PLAIN_INTERVAL` seconds while it runs (when its percentage changed, or after
    :data:`PLAIN_HEARTBEAT` seconds without a line), one when it ends. No carriage returns, no
    terminal control sequences;
``"off"``
    nothing.

A bar never goes backwards: the fraction shown for a stage is the largest one reported so far
(the library's measures are estimates, and some, like the ratio of two bounds, can move both ways).
The display is a side channel: nothing it does changes a result, and an error while drawing it is
the display's own (a closed stderr silences it).
"""

from __future__ import annotations

import atexit
import math
import os
import sys
import threading
import time
from collections.abc import Callable
from typing import Any, Literal, TextIO

__all__ = ["PLAIN_HEARTBEAT", "PLAIN_INTERVAL", "Progress", "ProgressMode", "get_progress_mode", "progress_shown", "set_progress_mode"]

#: The display modes of :func:`set_progress_mode`.
ProgressMode = Literal["auto", "on", "off"]
_MODES = ("auto", "on", "off")
#: Least number of seconds between two plain (non-terminal) lines of the same stage.
PLAIN_INTERVAL = 0.5
#: A plain line is also written after this many seconds without one, even when the percentage is
#: unchanged (a CI log shows that a long stage is alive).
PLAIN_HEARTBEAT = 10.0

_mode: ProgressMode = "auto"
_clock: Callable[[], float] = time.monotonic  # replaced by tests (no timed assertions)


def set_progress_mode(mode: ProgressMode) -> None:
    """Set where later :class:`Progress` bars are shown (the command line's ``--progress`` / ``-q``).

    Parameters
    ----------
    mode : {"auto", "on", "off"}
        ``"auto"``: when stderr is a terminal; ``"on"``: also when it is not (plain lines);
        ``"off"``: never. A ``Progress(enabled=...)`` overrides it.

    Raises
    ------
    ValueError
        For any other value.
    """
    global _mode
    if mode not in _MODES:
        raise ValueError(f"progress mode: expected one of {', '.join(_MODES)}, found {mode!r}")
    _mode = mode


def get_progress_mode() -> ProgressMode:
    """The current mode of :func:`set_progress_mode`.

    Returns
    -------
    {"auto", "on", "off"}
        The mode.
    """
    return _mode


def _isatty(stream: Any) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):
        return False


def progress_shown(enabled: bool | None = None) -> bool:
    """Whether a bar is shown: ``enabled`` when given, else by the mode (see the module docstring).

    Parameters
    ----------
    enabled : bool or None
        An explicit choice, or None for the mode's.

    Returns
    -------
    bool
        True when the bar is drawn.
    """
    if enabled is not None:
        return bool(enabled)
    if _mode == "off":
        return False
    return _mode == "on" or _isatty(sys.stderr)


def _same_terminal(a: Any, b: Any) -> bool:
    """Whether two streams are terminals and the same one (then a line on one must not cut the bar on the other)."""
    if not (_isatty(a) and _isatty(b)):
        return False
    try:
        sa, sb = os.fstat(a.fileno()), os.fstat(b.fileno())
    except (AttributeError, ValueError, OSError):
        return True  # both terminals, identity unknown: assume the same (the safe side)
    return (sa.st_dev, sa.st_ino, sa.st_rdev) == (sb.st_dev, sb.st_ino, sb.st_rdev)


def _fmt_seconds(s: float) -> str:
    return f"{s:.1f} s" if s < 60 else f"{int(s // 60)} min {s % 60:04.1f} s"


class _Plain:
    """Plain lines on a stream that is not a terminal: readable in a CI log."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self.last_write = -math.inf
        self.last_pct = -1

    def _write(self, text: str) -> None:
        try:
            self.stream.write(text + "\n")
            self.stream.flush()
        except (OSError, ValueError):  # stderr closed: the progress is a side channel
            pass

    def begin(self, title: str) -> None:
        self.last_write, self.last_pct = -math.inf, -1

    def update(self, title: str, frac: float, detail: str, elapsed: float) -> None:
        pct = int(100 * frac)
        now = _clock()
        quiet_for = now - self.last_write
        if quiet_for < PLAIN_INTERVAL or (pct == self.last_pct and quiet_for < PLAIN_HEARTBEAT):
            return
        self.last_write, self.last_pct = now, pct
        self._write(f"{title}: {pct:3d}%" + (f", {detail}" if detail else "") + f" ({_fmt_seconds(elapsed)})")

    def end(self, title: str, frac: float, detail: str, elapsed: float) -> None:
        state = "done" if frac >= 1.0 else f"ended at {int(100 * frac)}%"
        self._write(f"{title}: {state}" + (f", {detail}" if detail else "") + f" ({_fmt_seconds(elapsed)})")

    def line(self, text: str) -> None:
        _write_stdout(text)

    def close(self) -> None:
        pass


class _Live:
    """A live multi-line display on a terminal, drawn by rich: one bar per stage, finished stages kept."""

    def __init__(self, stream: TextIO) -> None:
        from rich.console import Console
        from rich.progress import BarColumn, TaskProgressColumn, TextColumn, TimeElapsedColumn
        from rich.progress import Progress as RichProgress

        self.stream = stream
        self.console = Console(file=stream, highlight=False)
        self.rich = RichProgress(TextColumn("{task.description}"), BarColumn(bar_width=30), TaskProgressColumn(),
                                 TimeElapsedColumn(), TextColumn("{task.fields[detail]}"),
                                 console=self.console, transient=True, redirect_stdout=False, redirect_stderr=False,
                                 refresh_per_second=8)
        self.task: Any = None
        self.started = False
        _ACTIVE.add(self)

    def _start(self) -> None:
        if not self.started:
            self.rich.start()
            self.started = True

    def begin(self, title: str) -> None:
        self._start()
        self.task = self.rich.add_task(title, total=1.0, detail="")

    def update(self, title: str, frac: float, detail: str, elapsed: float) -> None:
        self.rich.update(self.task, completed=frac, detail=detail)

    def end(self, title: str, frac: float, detail: str, elapsed: float) -> None:
        state = "" if frac >= 1.0 else f"ended at {int(100 * frac)}%"
        self.rich.update(self.task, completed=frac, detail=", ".join(s for s in (detail, state) if s))
        self.rich.stop_task(self.task)  # its elapsed time stops

    def line(self, text: str) -> None:
        if self.started and _same_terminal(sys.stdout, self.stream):
            # erase the bars (transient), write the line, draw them again below it
            self.rich.stop()
            _write_stdout(text)
            self.rich.start()
        else:
            _write_stdout(text)

    def close(self) -> None:
        _ACTIVE.discard(self)
        if self.started:
            final = self.rich.get_renderable()
            self.rich.stop()
            self.started = False
            if self.rich.tasks:
                self.console.print(final)  # the stages' final state stays on the terminal


_ACTIVE: set[_Live] = set()


@atexit.register
def _stop_live_displays() -> None:  # an error ended the command with a bar on screen
    for d in list(_ACTIVE):
        try:
            d.rich.stop()
        except Exception:  # noqa: BLE001 - at exit, a display that cannot stop is left as it is
            pass
    _ACTIVE.clear()


def _write_stdout(text: str) -> None:
    sys.stdout.write(text + "\n")
    sys.stdout.flush()


class Progress:
    """The progress of a long command on stderr: one bar per stage, with counts and elapsed time.

    Called with the fraction done (0..1), it is the library's ``progress(fraction)`` callback;
    :meth:`stage` is its ``progress(stage, fraction)`` callback and :meth:`counter` makes a
    ``progress(done, total)`` one. Shown according to the mode (:func:`set_progress_mode`): a live
    display drawn by rich when stderr is a terminal, plain lines when the mode is ``"on"`` and it
    is not, nothing when it is ``"off"``. Also a context manager (:meth:`close` on exit).

    Parameters
    ----------
    label : str
        Text before each bar (``"certifying"``); a stage's bar reads ``label (stage)``.
    enabled : bool or None
        Show the bar (True: on any stream, as plain lines when stderr is not a terminal; False:
        never); default None: by the mode.
    """

    def __init__(self, label: str, *, enabled: bool | None = None) -> None:
        self.label = label
        self.enabled = progress_shown(enabled)
        self._display: _Plain | _Live | None = None
        self._lock = threading.RLock()
        self._title: str | None = None
        self._frac = 0.0
        self._detail = ""
        self._t0 = 0.0

    # -- the callbacks -------------------------------------------------------------------------
    def __call__(self, frac: float) -> None:
        """Show ``frac`` (clipped to 0..1; never below what was shown) on the bar of ``label``.

        Parameters
        ----------
        frac : float
            Fraction of the work done.
        """
        self._update(self.label, frac, None)

    def stage(self, name: str, frac: float, detail: str | None = None) -> None:
        """Show the stage ``name`` at ``frac``; a new stage ends the bar of the previous one and
        starts its own (the library's ``progress(stage, fraction)`` callback).

        Parameters
        ----------
        name : str
            The stage (shown as ``label (name)``).
        frac : float
            Fraction of the stage done (clipped to 0..1; never below what was shown).
        detail : str or None
            Counts or other short text after the bar (``"84 boxes"``); None keeps the last one.
        """
        self._update(f"{self.label} ({name})", frac, detail)

    def counter(self, name: str, unit: str) -> Callable[[int, int], None]:
        """A ``progress(done, total)`` callback for the stage ``name``, counting ``unit``.

        Parameters
        ----------
        name : str
            The stage.
        unit : str
            What is counted (``"leaves"``, ``"rounds"``, ``"boxes"``).

        Returns
        -------
        callable
            ``f(done, total)``: the stage at ``done / total`` with the detail ``"done/total unit"``.
        """

        def report(done: int, total: int) -> None:
            self.stage(name, done / total if total > 0 else 0.0, f"{done}/{total} {unit}")

        return report

    def line(self, text: str) -> None:
        """Print ``text`` (one line) on stdout at once, flushed, above the live bars.

        When stdout and stderr are the same terminal the bars are erased first and drawn again
        below the line, so the two never cut into each other. Printed whether or not a bar is shown.

        Parameters
        ----------
        text : str
            The line, without its newline.
        """
        with self._lock:
            if self._display is not None:
                self._display.line(text)
            else:
                _write_stdout(text)

    def close(self) -> None:
        """End the current stage's bar and the display (a live display leaves each stage's final
        state on the terminal). Calling it again does nothing."""
        with self._lock:
            self._end_stage()
            if self._display is not None:
                self._display.close()
                self._display = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # -- inside ----------------------------------------------------------------------------------
    def _open(self) -> _Plain | _Live:
        if self._display is None:
            stream = sys.stderr
            if _isatty(stream):
                try:
                    self._display = _Live(stream)
                except ImportError:  # rich missing: plain lines still work
                    self._display = _Plain(stream)
            else:
                self._display = _Plain(stream)
        return self._display

    def _end_stage(self) -> None:
        if self._title is not None and self._display is not None:
            self._display.end(self._title, self._frac, self._detail, _clock() - self._t0)
        self._title = None

    def _update(self, title: str, frac: float, detail: str | None) -> None:
        if not self.enabled:
            return
        with self._lock:
            display = self._open()
            if title != self._title:
                self._end_stage()
                self._title, self._frac, self._detail, self._t0 = title, 0.0, "", _clock()
                display.begin(title)
            try:
                f = float(frac)
            except (TypeError, ValueError):
                f = math.nan
            if math.isfinite(f):
                self._frac = max(self._frac, min(max(f, 0.0), 1.0))
            if detail is not None:
                self._detail = detail
            display.update(title, self._frac, self._detail, _clock() - self._t0)
