"""Compiled and plain Python are one source: same outputs on the report drives.

The plain-Python side runs in a subprocess with SINGLETRACK_JIT=0 (the switch
is read at import). To keep it fast the drives run at dt = 0.01 s (the
report's own step) over their full duration, and test1 also at dt = 1 ms
over its first 25 s (drive-off, shifts, roll-out start).

Also: the numba cache falls back when the package folder is read-only, and
importing never fails because of the cache.
"""

from __future__ import annotations

import math
import os
import shutil
import stat
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

import singletrack
from singletrack.scenario import load_scenario

SRC = Path(singletrack.__file__).resolve().parent
REL_TOL = 1e-12
#: (scenario, dt, duration or None for the full drive)
DRIVES = [
    ("test1", 0.01, None),
    ("test2", 0.01, None),
    ("test3", 0.01, None),
    ("stop_and_go", 0.01, None),
    ("reverse", 0.01, None),
    ("parking", 0.01, None),
    ("test1", 0.001, 25.0),
]

_CHILD = r"""
import sys, dataclasses, numpy as np, singletrack
from singletrack._jit import JIT_ENABLED
from singletrack.scenario import load_scenario
assert not JIT_ENABLED, "SINGLETRACK_JIT=0 was not honoured"
out = {}
for i, (name, dt, dur) in enumerate(eval(sys.argv[2])):
    sc = load_scenario(name)
    if dur is not None:
        sc = dataclasses.replace(sc, duration_s=dur)
    out[f"d{i}"] = singletrack.simulate(sc, dt=dt).data
np.savez(sys.argv[1], **out)
"""


def _run(name, dt, dur):
    import dataclasses

    sc = load_scenario(name)
    if dur is not None:
        sc = dataclasses.replace(sc, duration_s=dur)
    return singletrack.simulate(sc, dt=dt).data


def _rel_diff(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| / max(|a|, |b|) over the entries where either is nonzero."""
    scale = np.maximum(np.abs(a), np.abs(b))
    nz = scale > 0
    return float(np.max(np.abs(a - b)[nz] / scale[nz])) if nz.any() else 0.0


@pytest.fixture(scope="module")
def plain_python(tmp_path_factory):
    path = tmp_path_factory.mktemp("plain") / "plain.npz"
    env = dict(os.environ, SINGLETRACK_JIT="0")
    subprocess.run([sys.executable, "-c", _CHILD, str(path), repr(DRIVES)], env=env, check=True, timeout=300)
    with np.load(path) as f:
        return {k: f[k] for k in f.files}


@pytest.mark.parametrize("i", range(len(DRIVES)), ids=[f"{n}-dt{dt}" for n, dt, _ in DRIVES])
def test_compiled_equals_plain_python(plain_python, i):
    name, dt, dur = DRIVES[i]
    compiled = _run(name, dt, dur)
    plain = plain_python[f"d{i}"]
    assert compiled.shape == plain.shape
    assert np.isfinite(compiled).all()
    # the same values where one is zero and the other is not would be a relative difference of 1
    worst = _rel_diff(compiled, plain)
    assert worst <= REL_TOL, f"{name} at dt={dt}: relative difference {worst:.3e} > {REL_TOL:g}"


def test_jit_switch_really_switches(plain_python):
    """The comparison above would be empty if both sides were compiled: the
    compiled side must be numba dispatchers, the child checked it was not."""
    from singletrack import vehicle

    assert hasattr(vehicle.evaluate_wheels, "py_func")


# ---- numba cache fallback --------------------------------------------------------------------

_CACHE_CHILD = r"""
from singletrack.physics import road
print("GRADE", road.grade_angle(0.3, 0.3, 0.0, 0.0, 3.0))
"""

_RUN_CHILD = r"""
import singletrack
r = singletrack.simulate("stop_and_go", dt=0.01, variant="thesis")
print("ROWS", len(r), float(r["vx_mps"][-1]))
"""


def _readonly_copy(root: Path) -> Path:
    """A copy of the package (no __pycache__) with every folder and file read-only."""
    pkg = root / "pkg" / "singletrack"
    shutil.copytree(SRC, pkg, ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    for dirpath, _dirnames, filenames in os.walk(root / "pkg"):
        for f in filenames:
            os.chmod(os.path.join(dirpath, f), 0o444)
        os.chmod(dirpath, 0o555)
    return root / "pkg"


def _child_env(home: Path, pythonpath: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_") and k != "XDG_CACHE_HOME"}
    env.update(HOME=str(home), PYTHONPATH=str(pythonpath), SINGLETRACK_JIT="1", PYTHONDONTWRITEBYTECODE="1")
    return env


def _as_unprivileged():
    """Root ignores file modes: drop the capabilities that let it (the child
    still runs as root, so it can reach the interpreter wherever it lives)."""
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


def test_read_only_package_uses_user_cache_and_read_only_home_still_runs():
    root = Path(tempfile.mkdtemp(prefix="st_ro_"))
    try:
        os.chmod(root, 0o755)
        pkgpath = _readonly_copy(root)
        home = root / "home"
        home.mkdir()
        demote = _as_unprivileged()
        home_ro = root / "home_ro"
        home_ro.mkdir()
        os.chmod(home_ro, 0o555)
        # both children at once:
        # 1. package read-only, home writable: a compiled function is cached under ~/.cache
        # 2. package and home read-only (no cache location at all): a whole run loop compiles
        #    and runs as it does here (the report's model: the same loop and cache doors as
        #    the wheel model's, compiled in a fraction of its time)
        procs = [
            subprocess.Popen(
                [sys.executable, "-c", child],
                env=_child_env(h, pkgpath),
                cwd=root,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
                preexec_fn=demote,
            )
            for h, child in ((home, _CACHE_CHILD), (home_ro, _RUN_CHILD))
        ]
        # the limit only catches a hang, it times nothing
        (out1, err1), (out2, err2) = [p.communicate(timeout=900) for p in procs]
        assert procs[0].returncode == 0, err1[-2000:]
        assert out1.split() == ["GRADE", repr(math.atan2(0.3, 3.0))]
        cached = list((home / ".cache").rglob("*grade_angle*.nbi"))
        assert cached, "numba did not fall back to the user cache folder"
        assert not list(pkgpath.rglob("*.nbi")), "cache files appeared in the read-only package"
        assert procs[1].returncode == 0, err2[-2000:]
        here = singletrack.simulate("stop_and_go", dt=0.01, variant="thesis")
        assert out2.split() == ["ROWS", str(len(here)), repr(float(here["vx_mps"][-1]))], "bit for bit as here"
    finally:
        for dirpath, _dirnames, _filenames in os.walk(root):
            os.chmod(dirpath, stat.S_IRWXU)
        shutil.rmtree(root, ignore_errors=True)
