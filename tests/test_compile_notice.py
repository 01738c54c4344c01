"""The cold start, in one test: a door that must first compile the model says so once, a warm cache
says nothing and its kernels are loaded, not compiled, a corrupted cache file is discarded with
one warning and compiled again (never a traceback on every run), and the cache needs no write
access to the package.

The package is a read-only copy, and the children run without the right to write where the
modes forbid it (root's override capabilities dropped). One child compiles into an empty home
of this test's own (the one cold compile of the suite: the cache falls back to ``~/.cache``,
nothing is written into the package); a second, on the same home, must then find everything
cached; a third finds the kernel's files corrupted, a fourth finds them rewritten. Beside the
cold child, one with a read-only home too (no cache folder anywhere) still compiles and runs a
function. The children run the report's model (``variant="thesis"``): its kernels go through
the same doors, notice and cache as the wheel model's and compile in a fraction of the time."""

from __future__ import annotations

import math
import os
import shutil
import stat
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


#: Nothing writable anywhere: the function compiles without a cache and runs.
NO_CACHE_CHILD = r"""
from singletrack.physics import road
print("GRADE", road.grade_angle(0.3, 0.3, 0.0, 0.0, 3.0))
"""


def _readonly_copy(root: Path) -> Path:
    """A copy of the package (no __pycache__) with every folder and file read-only."""
    pkg = root / "pkg" / "singletrack"
    shutil.copytree(SRC / "singletrack", pkg, ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    for dirpath, _dirnames, filenames in os.walk(root / "pkg"):
        for f in filenames:
            os.chmod(os.path.join(dirpath, f), 0o444)
        os.chmod(dirpath, 0o555)
    return root / "pkg"


def _as_unprivileged():
    """Root ignores file modes: drop the capabilities that let it (the child still runs as
    root, so it can reach the interpreter wherever it lives)."""
    if os.geteuid() != 0:
        return None
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    PR_CAPBSET_DROP = 24
    caps = (1, 2, 3)  # CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH, CAP_FOWNER

    def drop():
        for cap in caps:
            if libc.prctl(PR_CAPBSET_DROP, cap, 0, 0, 0) != 0:
                raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP) failed")

    return drop


def _start(code: str, home: Path, pkg: Path, *args: str) -> subprocess.Popen:
    """A child on the read-only package with ``home`` as its home, no cache folder named."""
    drop = ("NUMBA_", "SINGLETRACK_CACHE_DIR", "SINGLETRACK_JIT", "XDG_CACHE_HOME")
    env = {k: v for k, v in os.environ.items() if not k.startswith(drop)}
    env.update(HOME=str(home), PYTHONPATH=str(pkg), PYTHONDONTWRITEBYTECODE="1")
    return subprocess.Popen(
        [sys.executable, "-W", "default", "-c", code, *args],
        env=env,
        cwd=home,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_as_unprivileged(),
    )


def _finished(proc: subprocess.Popen) -> subprocess.CompletedProcess:
    out, err = proc.communicate(timeout=900)  # the limit only catches a hang, it times nothing
    assert proc.returncode == 0, err[-2000:]
    assert "Traceback" not in err, err[-2000:]
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def _child(home: Path, pkg: Path, out: Path) -> subprocess.CompletedProcess:
    return _finished(_start(CHILD, home, pkg, str(out)))


def _loaded(proc: subprocess.CompletedProcess) -> dict[str, tuple[int, int]]:
    """Kernel name -> (loads from the cache, compiles) in the child."""
    rows = [line.split()[1:] for line in proc.stdout.splitlines() if line.startswith("LOADED ")]
    return {name: (int(hits), int(misses)) for name, hits, misses in rows}


@pytest.mark.skipif(not JIT_ENABLED, reason="the notice is about compiling; with SINGLETRACK_JIT=0 nothing compiles")
def test_cold_start_says_it_once_then_loads_and_recovers_from_corrupt_files(tmp_path):
    os.chmod(tmp_path, 0o755)
    pkg = _readonly_copy(tmp_path)
    home, home_ro, out = tmp_path / "home", tmp_path / "home_ro", tmp_path / "out"
    home.mkdir()
    home_ro.mkdir()
    out.mkdir()
    os.chmod(home_ro, 0o555)
    try:
        cold_proc = _start(CHILD, home, pkg, str(out))
        no_cache = _finished(_start(NO_CACHE_CHILD, home_ro, pkg))
        cold = _finished(cold_proc)
        assert no_cache.stdout.split() == ["GRADE", repr(math.atan2(0.3, 3.0))]
        assert not list(home_ro.iterdir())
        cache = home / ".cache" / "singletrack"
        assert list(cache.rglob("*.nbi")), "numba did not fall back to the user cache folder"
        assert not list(pkg.rglob("*.nb[ic]")), "cache files appeared in the read-only package"
        assert cold.stderr.count(COMPILE_NOTICE) == 1, cold.stderr[-2000:]
        assert f"RECORDS [('singletrack', 'INFO', {COMPILE_NOTICE!r})]" in cold.stdout
        assert _loaded(cold) == {"simulator_step__report": (0, 1), "run_loop__report": (0, 1)}, cold.stdout
        warm = _child(home, pkg, out)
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
        broken = _child(home, pkg, out)
        discarded = [line for line in broken.stderr.splitlines() if "cache" in line and "discarded" in line]
        assert len(discarded) == 1, broken.stderr[-2000:]
        assert _loaded(broken)["simulator_step__report"] == (0, 1)
        again = _child(home, pkg, out)  # the files were rewritten: loaded silently
        assert "discarded" not in again.stderr, again.stderr[-2000:]
        assert _loaded(again)["simulator_step__report"] == (1, 0)
    finally:
        for dirpath, _dirnames, _filenames in os.walk(tmp_path):
            os.chmod(dirpath, stat.S_IRWXU)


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
