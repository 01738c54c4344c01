"""The one progress bar: what it draws for a batch and for a single run, and when it stays silent."""

import io

from singletrack.batch import ProgressBar as BatchBar
from singletrack.progress import ProgressBar


def test_batch_bar_counts_jobs_and_ends_the_line():
    out = io.StringIO()
    bar = ProgressBar("grid", stream=out, width=10)
    bar(4, 10)
    bar(10, 10)
    text = out.getvalue()
    assert "\rgrid: [####......] 4/10 jobs" in text
    assert "\rgrid: [##########] 10/10 jobs" in text and text.endswith(" s\n")
    assert BatchBar is ProgressBar


def test_run_bar_shows_percent_and_ignores_the_first_row():
    out = io.StringIO()
    bar = ProgressBar("test1", stream=out, width=4, unit=None, restart_at_first=True)
    bar(1, 8)
    assert out.getvalue() == ""
    bar(2, 8)
    assert "\rtest1: [#...]  25.0%" in out.getvalue()


def test_a_short_run_prints_nothing():
    out = io.StringIO()
    bar = ProgressBar("x", stream=out, unit=None, show_after_s=60.0)
    bar(5, 10)
    bar(10, 10)
    assert out.getvalue() == ""
