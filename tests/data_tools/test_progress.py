"""The one progress-bar factory: tqdm on stderr, silent with --quiet, a no-op without tqdm."""

from __future__ import annotations

import sys

import pytest

from data_tools.progress import NoProgress, progress_bar


def test_bar_on_stderr_unless_quiet(capsys: pytest.CaptureFixture[str]) -> None:
    with progress_bar(4, "reading", unit="msg", leave=True) as bar:
        bar.update(4)
    out, err = capsys.readouterr()
    assert out == "" and "reading: 100%" in err and "4/4" in err
    with progress_bar(4, "reading", unit="msg", quiet=True) as bar:
        bar.update(4)
    assert capsys.readouterr() == ("", "")


def test_without_tqdm_a_bar_that_does_nothing(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "tqdm", None)  # import tqdm now raises ImportError
    with progress_bar(10, "x", unit="scan") as bar:
        assert isinstance(bar, NoProgress)
        bar.update(3)
        bar.set_postfix(loss="1")
    assert capsys.readouterr() == ("", "")
