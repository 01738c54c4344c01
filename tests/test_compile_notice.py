"""The cold start, in one test: a door that must first compile the model says so once, a warm cache
says nothing and its kernels are loaded, not compiled, and a corrupted cache file is discarded with
one warning and compiled again (never a traceback on every run).

One child process compiles into an empty cache folder of this test's own (the one cold compile of
the suite); a second child, on the same folder, must then find everything cached; a third finds
the kernel's files corrupted, a fourth finds them rewritten. The children run the report's model
(``variant="thesis"``): its kernels go through the same doors, notice and cache as the wheel
model's and compile in a fraction of the time."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from singletrack._jit import COMPILE_NOTICE, JIT_ENABLED, compile_notice

SRC = Path(__file__).resolve().parents[1] / "src"

# The library door (Simulator) with a logging handler of its own, then the CLI door twice.
CHILD = r"""
import logging, sys
records = []
class Keep(logging.Handler):
    def emit(self, record):
        records.append((record.name, record.levelname, record.getMessage()))
log = logging.getLogger("singletrack")
log.addHandler(Keep())
log.setLevel(logging.INFO)
import singletrack
from singletrack.cli import main
singletrack.Simulator(variant="thesis")
print("RECORDS", repr(records))
sys.stdout.flush()
for _ in range(2):
    assert main(["run", "test1", "--duration", "1", "--variant", "thesis", "--out", sys.argv[1]]) == 0
from singletrack.simulation import RUN_LOOP, SIMULATOR_STEP
for kernel in (SIMULATOR_STEP["report"], RUN_LOOP["report"]):
    print("LOADED", kernel.__name__, sum(kernel.stats.cache_hits.values()), sum(kernel.stats.cache_misses.values()))
"""


def _child(cache: Path, out: Path) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "SINGLETRACK_JIT")}
    env["SINGLETRACK_CACHE_DIR"] = str(cache)
    env["PYTHONPATH"] = str(SRC) + os.pathsep + env.get("PYTHONPATH", "")
    proc = subprocess.run(
        [sys.executable, "-W", "default", "-c", CHILD, str(out)], env=env, capture_output=True, text=True, timeout=900
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr, proc.stderr[-2000:]
    return proc


def _loaded(proc: subprocess.CompletedProcess) -> dict[str, tuple[int, int]]:
    """Kernel name -> (loads from the cache, compiles) in the child."""
    rows = [line.split()[1:] for line in proc.stdout.splitlines() if line.startswith("LOADED ")]
    return {name: (int(hits), int(misses)) for name, hits, misses in rows}


@pytest.mark.skipif(not JIT_ENABLED, reason="the notice is about compiling; with SINGLETRACK_JIT=0 nothing compiles")
def test_cold_start_says_it_once_then_loads_and_recovers_from_corrupt_files(tmp_path):
    cache = tmp_path / "cache"
    cold = _child(cache, tmp_path / "out")
    assert cold.stderr.count(COMPILE_NOTICE) == 1, cold.stderr[-2000:]
    assert f"RECORDS [('singletrack', 'INFO', {COMPILE_NOTICE!r})]" in cold.stdout
    assert _loaded(cold) == {"simulator_step__report": (0, 1), "run_loop__report": (0, 1)}, cold.stdout
    warm = _child(cache, tmp_path / "out")
    assert COMPILE_NOTICE not in warm.stderr, warm.stderr[-2000:]
    assert "RECORDS []" in warm.stdout
    # the second process compiles nothing: each kernel is one load from the cache
    assert _loaded(warm) == {"simulator_step__report": (1, 0), "run_loop__report": (1, 0)}, warm.stdout

    data = sorted(cache.rglob("simulation.simulator_step__report-*.nbc"))
    index = sorted(cache.rglob("report.evaluate-*.nbi"))
    assert data and index
    for path in data:
        blob = path.read_bytes()
        path.write_bytes(blob[: len(blob) // 2] + b"garbage" * 8)
    for path in index:
        path.write_bytes(b"not a pickle at all")
    broken = _child(cache, tmp_path / "out")
    discarded = [line for line in broken.stderr.splitlines() if "cache" in line and "discarded" in line]
    assert len(discarded) == 1, broken.stderr[-2000:]
    assert _loaded(broken)["simulator_step__report"] == (0, 1)
    again = _child(cache, tmp_path / "out")  # the files were rewritten: loaded silently
    assert "discarded" not in again.stderr, again.stderr[-2000:]
    assert _loaded(again)["simulator_step__report"] == (1, 0)


def test_no_notice_for_cached_kernels_or_without_jit(monkeypatch, capsys):
    """A kernel that is cached (or everything, with JIT off) gives no line; an uncached one gives
    it once per process and stream kind."""
    import singletrack._jit as jit_module

    monkeypatch.setattr(jit_module, "_NOTICED", set())
    monkeypatch.setattr(jit_module, "JIT_ENABLED", True)
    monkeypatch.setattr(jit_module, "is_cached", lambda name: name == "warm_kernel")
    assert not compile_notice(["warm_kernel"], sys.stderr)
    assert compile_notice(["warm_kernel", "cold_kernel"], sys.stderr)
    assert not compile_notice(["cold_kernel"], sys.stderr)
    assert capsys.readouterr().err == COMPILE_NOTICE + "\n"
    monkeypatch.setattr(jit_module, "JIT_ENABLED", False)
    monkeypatch.setattr(jit_module, "_NOTICED", set())
    assert not compile_notice(["cold_kernel"], sys.stderr)
    assert capsys.readouterr().err == ""
