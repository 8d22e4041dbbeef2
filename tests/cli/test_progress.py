"""The progress bar of long commands: one bar per stage, each line ended, nothing when disabled."""

from __future__ import annotations

import pytest

from verify.cli.common import Progress


def test_one_bar_per_stage(capsys: pytest.CaptureFixture[str]) -> None:
    bar = Progress("certifying", enabled=True)
    bar.stage("epsilon", 0.5)
    bar.stage("epsilon", 0.5)  # unchanged: not redrawn
    bar.stage("inclusion proof", 0.25)
    bar.close()
    err = capsys.readouterr().err
    assert err.count("certifying (epsilon) [############") == 2  # 50 %, then 100 % when the stage ends
    assert "certifying (inclusion proof) [######                   ]  25%" in err
    assert err.endswith("100%\n") and err.count("\n") == 2 and "certifying [" not in err


def test_disabled_bar_writes_nothing(capsys: pytest.CaptureFixture[str]) -> None:
    bar = Progress("certifying", enabled=False)
    bar.stage("epsilon", 0.3)
    bar.close()
    assert capsys.readouterr().err == ""
