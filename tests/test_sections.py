"""Timing fpik paper's sections: timed jobs, the inline executor, the summary line."""

from __future__ import annotations

import pytest

from fpik_pin.experiments import sections


def test_timed_returns_the_value_and_the_time_it_took():
    value, wall, cpu = sections.timed(sum, range(200_000))
    assert value == sum(range(200_000))
    assert wall > 0 and cpu >= 0


def test_inline_executor_runs_at_once_and_hands_back_errors():
    pool = sections.InlineExecutor()
    assert pool.submit(divmod, 7, 2).result() == (3, 1)
    with pytest.raises(ZeroDivisionError):
        pool.submit(divmod, 1, 0).result()


def test_the_line_sums_each_section_in_the_report_order():
    t = sections.Timings()
    t.add("figures", 1.0, 0.5)
    t.add("runs", 2.0, 1.5)
    t.add("runs", 3.0, 2.5)
    assert t.run("report", lambda x, y=0: x + y, 1, y=2) == 3
    t.finish()
    line = t.line()
    assert line.index("runs 4.0 s CPU / 5.0 s wall (2 jobs)") < line.index("figures 0.5 s CPU")
    assert line.index("figures") < line.index("report")
    assert t.total_wall > 0 and t.jobs == {"figures": 1, "runs": 2, "report": 1}
