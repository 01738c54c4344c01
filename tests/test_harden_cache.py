"""The compiled-code cache: the default folder is private to the user. (A corrupted file is
discarded and recompiled with one warning: tests/test_compile_notice.py, the suite's one cold start.)"""

import os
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
