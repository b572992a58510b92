"""Progress bars: tqdm on stderr when enabled, a transparent pass-through otherwise."""

import sys

import pytest

from adpkit._progress import progress


def test_enabled_bar_yields_every_item_and_draws_on_stderr(capsys):
    pytest.importorskip("tqdm", reason="tqdm (the 'progress' extra) is not installed")
    assert list(progress(range(5), total=5, desc="demo", enabled=True)) == [0, 1, 2, 3, 4]
    assert "demo" in capsys.readouterr().err


def test_disabled_by_default_off_a_terminal_and_by_the_environment(capsys, monkeypatch):
    assert list(progress(iter("abc"))) == ["a", "b", "c"]  # stderr is captured: not a tty
    monkeypatch.setenv("ADPKIT_PROGRESS", "0")
    assert list(progress(range(3), enabled=None)) == [0, 1, 2]
    assert capsys.readouterr().err == ""


def test_environment_forces_bars_on_and_notebooks_get_them(capsys, monkeypatch):
    pytest.importorskip("tqdm", reason="tqdm (the 'progress' extra) is not installed")
    from adpkit._progress import progress_enabled

    monkeypatch.setenv("ADPKIT_PROGRESS", "1")  # on, although stderr is not a terminal
    assert progress_enabled()
    assert list(progress(range(3), desc="forced")) == [0, 1, 2]
    assert "forced" in capsys.readouterr().err
    monkeypatch.delenv("ADPKIT_PROGRESS")
    assert not progress_enabled()  # captured stderr, no kernel
    monkeypatch.setitem(sys.modules, "ipykernel", object())
    assert progress_enabled()
