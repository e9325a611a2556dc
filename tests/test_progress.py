"""Progress bars: drawn on a terminal only, never when quiet; one helper decides everywhere."""

from __future__ import annotations

import io
import re
from pathlib import Path

import pytest

import fpik_pin as fp
from fpik_pin.progress import on_terminal, progress_bar
from tests.helpers import Q0, scenario1_targets

ROOT = Path(__file__).resolve().parent.parent


class Terminal(io.StringIO):
    """A stream that says it is a terminal."""

    def isatty(self) -> bool:
        return True


def test_a_bar_is_drawn_on_a_terminal_only():
    log, tty = io.StringIO(), Terminal()
    assert not on_terminal(log) and on_terminal(tty)
    assert list(progress_bar(range(3), file=log, desc="x")) == [0, 1, 2]
    assert log.getvalue() == ""
    for _ in progress_bar(range(3), file=tty, desc="x"):
        pass
    assert "x: 100%" in tty.getvalue()


def test_quiet_draws_nothing_even_on_a_terminal():
    tty = Terminal()
    bar = progress_bar(total=3, enabled=False, file=tty)
    bar.update(3)
    bar.close()
    assert tty.getvalue() == ""


def test_a_closed_stream_is_not_a_terminal():
    stream = io.StringIO()
    stream.close()
    assert not on_terminal(stream)


@pytest.mark.parametrize("terminal", [False, True])
def test_track_draws_its_bar_on_a_terminal_only(nominal, exact, monkeypatch, terminal):
    stderr = Terminal() if terminal else io.StringIO()
    monkeypatch.setattr("sys.stderr", stderr)
    targets = scenario1_targets(nominal, points=5)
    fp.track(nominal, fp.ModelPlant(exact), targets, Q0, fp.FPISolver(), progress=True)
    assert ("track (fpi)" in stderr.getvalue()) == terminal


@pytest.mark.parametrize("terminal", [False, True])
def test_track_batch_draws_its_bar_on_a_terminal_only(nominal, exact, monkeypatch, terminal):
    """Issue 16: tqdm bars were drawn into non-terminal logs (batch, fpik paper, noise study)."""
    from concurrent.futures import ThreadPoolExecutor

    from fpik_pin.batch import TrackTask, track_batch

    stderr = Terminal() if terminal else io.StringIO()
    monkeypatch.setattr("sys.stderr", stderr)
    task = TrackTask(nominal, fp.ModelPlant(exact), scenario1_targets(nominal, points=3), Q0)
    with ThreadPoolExecutor(1) as pool:
        track_batch([task, task], pool, progress=True)
    assert ("track_batch" in stderr.getvalue()) == terminal


def test_every_bar_goes_through_the_helper():
    """No tqdm outside fpik_pin/progress.py: in the package, scripts/, benchmarks/, examples/."""
    uses = re.compile(r"^\s*(from tqdm|import tqdm)", re.M)
    offenders = [
        str(p.relative_to(ROOT))
        for folder in ("fpik_pin", "scripts", "benchmarks", "examples")
        for p in (ROOT / folder).rglob("*.py")
        if p.name != "progress.py" and uses.search(p.read_text(encoding="utf-8"))
    ]
    assert offenders == []
