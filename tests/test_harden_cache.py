"""The compiled-code cache: a corrupted file is discarded and recompiled with one
warning (never a traceback on every run); the default folder is private to the user."""

import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from singletrack import _jit

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.skipif(not _jit.JIT_ENABLED, reason="the cache exists only with numba")


def _run(env_extra, code="import singletrack as st; st.Simulator(); print('ran')"):
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"), **env_extra)
    env.pop("NUMBA_CACHE_DIR", None)
    return subprocess.run(
        [sys.executable, "-W", "default", "-c", code], capture_output=True, text=True, env=env, timeout=600
    )


def _warm_copy(tmp_path) -> Path:
    """A copy of this process's (warm) cache folder under tmp_path/<numba-digest>."""
    import singletrack

    singletrack.Simulator()  # compiles into (or loads from) the cache

    src = _jit.CACHE_FOLDER
    assert src is not None
    dst = tmp_path / "cache" / src.name
    shutil.copytree(src, dst)
    return dst


def test_corrupted_cache_files_are_discarded_with_one_warning(tmp_path):
    folder = _warm_copy(tmp_path)
    data = sorted(folder.rglob("simulation.simulator_step__wheels-*.nbc"))
    index = sorted(folder.rglob("vehicle.evaluate_wheels-*.nbi"))
    assert data and index
    # every one: the shared per-digest folder may also hold files an earlier checkout (same
    # sources, other path) compiled, which this one's index no longer names
    for path in data:
        blob = path.read_bytes()
        path.write_bytes(blob[: len(blob) // 2] + b"garbage" * 8)
    for path in index:
        path.write_bytes(b"not a pickle at all")
    r = _run({"SINGLETRACK_CACHE_DIR": str(tmp_path / "cache")})
    assert r.returncode == 0 and "ran" in r.stdout, r.stderr
    assert "Traceback" not in r.stderr
    warnings = [line for line in r.stderr.splitlines() if "cache" in line and "discarded" in line]
    assert len(warnings) == 1, r.stderr
    # the files were rewritten: the next run loads them silently
    r2 = _run({"SINGLETRACK_CACHE_DIR": str(tmp_path / "cache")})
    assert r2.returncode == 0 and "discarded" not in r2.stderr, r2.stderr


def test_default_cache_folder_is_private(tmp_path):
    home = tmp_path / "home"
    home.mkdir()
    code = "from singletrack import _jit; print(_jit.CACHE_FOLDER)"
    r = _run({"HOME": str(home), "XDG_CACHE_HOME": str(home / ".cache")}, code)
    assert r.returncode == 0, r.stderr
    folder = Path(r.stdout.strip())
    assert folder.parent == home / ".cache" / "singletrack"
    for f in (folder.parent, folder):
        assert stat.S_IMODE(f.stat().st_mode) == 0o700, f


def test_a_default_folder_others_can_write_is_made_private(tmp_path):
    base = tmp_path / "xdg" / "singletrack"
    base.mkdir(parents=True)
    base.chmod(0o777)
    code = "from singletrack import _jit; print(_jit.CACHE_FOLDER)"
    r = _run({"XDG_CACHE_HOME": str(tmp_path / "xdg")}, code)
    assert r.returncode == 0, r.stderr
    assert stat.S_IMODE(base.stat().st_mode) == 0o700
