"""The test suite's own bookkeeping in tests/conftest.py names files and tests that exist (a
renamed test would otherwise drop out of the serial part silently), and ``.ci/test`` compiles
the kernels before the parallel workers start."""

from pathlib import Path

import conftest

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


def test_ci_test_compiles_the_kernels_first_and_runs_the_clock_tests_above_the_rest():
    """The warm-up ends before any test starts; the parallel part runs at the lowest CPU
    priority, the real-clock (serial) part at normal priority beside it."""
    lines = [ln.strip() for ln in (ROOT / ".ci" / "test").read_text(encoding="utf-8").splitlines()]
    warm = next(i for i, ln in enumerate(lines) if ln.startswith("python tools/warm_cache.py"))
    waited = next(i for i, ln in enumerate(lines) if ln.startswith('wait_for "$warm"'))
    parallel = next(i for i, ln in enumerate(lines) if "python -m pytest" in ln and "not serial" in ln)
    serial = next(i for i, ln in enumerate(lines) if "python -m pytest" in ln and "-m serial" in ln)
    assert warm < waited < parallel < serial
    assert lines[parallel].startswith("low ") and lines[parallel].endswith("&")
    assert lines[serial].startswith("python -m pytest")
    assert any(ln.startswith("chrt --idle 0 nice -n 19") for ln in lines)
