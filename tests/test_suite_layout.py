"""The test suite's own bookkeeping in tests/conftest.py names files and tests that exist (a
renamed test would otherwise drop out of the serial part silently), and ``.ci/test`` compiles
the kernels before the parallel workers start."""

from pathlib import Path

import conftest
from script_helpers import load_script

ROOT = Path(__file__).resolve().parents[1]


def test_every_listed_file_and_test_exists():
    files = set(conftest.SERIAL_FILES) | set(conftest.LONG_FILES) | set(conftest.SPLIT_FILES)
    files |= {name.split("::")[0] for name in conftest.SERIAL_TESTS | conftest.SLOW_TESTS}
    missing = sorted(f for f in files if not (ROOT / f).is_file())
    assert not missing, missing
    for name in conftest.SERIAL_TESTS | conftest.SLOW_TESTS:
        path, test = name.split("::")
        assert f"def {test}(" in (ROOT / path).read_text(encoding="utf-8"), name
    assert not set(conftest.LONG_FILES) & conftest.SERIAL_FILES  # long files are parallel ones
    # a quiet clock test is a clock test (so it exists: checked above), and none opens a browser
    assert conftest.QUIET_CLOCK_FILES <= conftest.SERIAL_FILES
    assert conftest.QUIET_CLOCK_TESTS <= conftest.SERIAL_TESTS
    quiet = {name.split("::")[0] for name in conftest.QUIET_CLOCK_TESTS} | conftest.QUIET_CLOCK_FILES
    for f in quiet:
        text = (ROOT / f).read_text(encoding="utf-8").lower()
        assert "chromium" not in text and "playwright" not in text, f


def test_ci_test_compiles_the_kernels_first_and_runs_the_clock_tests_above_the_rest():
    """The clock (serial) tests start once the warm-up says their kernels are cached, at normal
    priority; the parallel part only once the whole warm-up has ended, at the lowest CPU priority."""
    lines = [ln.strip() for ln in (ROOT / ".ci" / "test").read_text(encoding="utf-8").splitlines()]
    warm = next(i for i, ln in enumerate(lines) if ln.startswith("python tools/warm_cache.py"))
    ready = next(i for i, ln in enumerate(lines) if ln.startswith('while [ ! -e "$ready" ]'))
    waited = next(i for i, ln in enumerate(lines) if ln.startswith('wait_for "$warm" warm_cache || status=1'))
    parallel = next(i for i, ln in enumerate(lines) if "python -m pytest" in ln and "not serial" in ln)
    busy = next(i for i, ln in enumerate(lines) if "python -m pytest" in ln and '-m "serial and not quiet_clock"' in ln)
    quiet = next(i for i, ln in enumerate(lines) if "python -m pytest" in ln and '-m "serial and quiet_clock"' in ln)
    assert '--lanes --ready "$ready"' in lines[warm]
    assert warm < ready < busy < quiet < waited < parallel
    assert lines[parallel].startswith("low ") and lines[parallel].endswith("&")
    for lane in (busy, quiet):
        assert lines[lane].startswith("python -m pytest") and lines[lane].endswith("&")
    assert any(ln.startswith("chrt --idle 0 nice -n 19") for ln in lines)


def test_the_warm_up_says_ready_after_the_clock_tests_kernels_and_lowers_the_rest(tmp_path, monkeypatch):
    """``warm_cache.py --lanes --ready FILE``: the model here first, FILE written once the clock
    tests' part has ended (before the gym's second lanes start), every other lane at the lowest
    priority, the gym's single-car part before the gym parts that call it."""
    tool = load_script("tools/warm_cache.py")
    ready = tmp_path / "ready"
    events = []

    class Lane:
        def __init__(self, name, low):
            self.name = name
            events.append(("start", name, low, ready.exists()))

        def wait(self):
            events.append(("end", self.name))
            return 0

    monkeypatch.setattr(tool, "warm", lambda parts: events.append(("here", *parts)))
    monkeypatch.setattr(tool, "_lane", Lane)
    assert tool.warm_in_lanes(ready) == 0 and ready.is_file()
    assert events[0] == ("here", "model")
    starts = {e[1]: e for e in events if e[0] == "start"}
    assert set(starts) == set(tool.PARTS) - {"model"}
    assert [name for name, (_, _, low, _) in starts.items() if not low] == [tool.CLOCK_PART]
    assert events.index(("end", tool.CLOCK_PART)) < events.index(("end", tool.GYM_FIRST))
    for name in ("gym-by-wire", "gym-many"):
        assert events.index(("end", tool.GYM_FIRST)) < events.index(starts[name]) and starts[name][3]
