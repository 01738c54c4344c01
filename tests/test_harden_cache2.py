"""Who the compiled-code cache trusts: every folder from the root down to ``numba-<digest>``, and
every file in it, must be the user's own; a folder or pickle planted by another user is never
loaded (the planted pickle would run code in this process). Planting another user's file needs
``chown``, so those tests run as root (as the suite does here); the mode checks run as anyone."""

from __future__ import annotations

import os
import pickle
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from singletrack import _jit

ROOT = Path(__file__).resolve().parents[1]
OTHER_UID = 65534  # "nobody"
pytestmark = pytest.mark.skipif(not _jit.JIT_ENABLED or not hasattr(os, "getuid"), reason="a numba cache on POSIX")
needs_root = pytest.mark.skipif(
    not hasattr(os, "geteuid") or os.geteuid() != 0, reason="planting another user's file needs chown (root)"
)

TINY = """from singletrack._jit import jit


@jit
def add_one(x):
    return x + 1.0
"""


@pytest.fixture
def cache_root(tmp_path, monkeypatch):
    """An empty cache root named by $SINGLETRACK_CACHE_DIR, and a fresh warn-once flag."""
    root = tmp_path / "cache"
    root.mkdir(mode=0o700)
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("SINGLETRACK_CACHE_DIR", str(root))
    monkeypatch.setattr(_jit, "_REFUSED", [False])
    return root


def _digest_folder(root: Path) -> Path:
    return root / f"numba-{_jit.source_digest()}"


def _refused(match: str) -> None:
    with pytest.warns(RuntimeWarning, match=match):
        assert _jit.cache_folder() is None


def test_an_own_private_root_is_used(cache_root):
    folder = _jit.cache_folder()
    assert folder == _digest_folder(cache_root.resolve())
    assert folder.is_dir() and folder.stat().st_uid == os.getuid()


@needs_root
def test_a_digest_folder_planted_by_another_user_is_not_used(cache_root):
    planted = _digest_folder(cache_root)
    planted.mkdir(mode=0o700)
    os.chown(planted, OTHER_UID, -1)
    _refused(f"{planted.name} is owned by uid {OTHER_UID}")


@needs_root
def test_a_file_of_another_user_inside_the_digest_folder_is_not_used(cache_root):
    sub = _digest_folder(cache_root) / "mods_0123"
    sub.mkdir(parents=True, mode=0o700)
    planted = sub / "tiny_mod.add_one-4.py311.nbi"
    planted.write_bytes(b"planted")
    os.chown(planted, OTHER_UID, -1)
    _refused("tiny_mod.add_one-4.py311.nbi is owned by uid")


@needs_root
def test_a_root_owned_by_another_user_is_not_used(cache_root):
    os.chown(cache_root, OTHER_UID, -1)
    _refused(f"{cache_root.name} is owned by uid {OTHER_UID}")


def test_a_root_others_can_write_is_not_used(cache_root):
    cache_root.chmod(0o777)
    _refused("can be written by its group or others")


def test_a_symlinked_digest_folder_is_not_used(cache_root, tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir(mode=0o700)
    _digest_folder(cache_root).symlink_to(elsewhere)
    _refused("is a symbolic link")


def test_a_folder_above_the_root_others_can_write_is_trusted_only_if_sticky(tmp_path, monkeypatch):
    shared = tmp_path / "shared"
    shared.mkdir()
    root = shared / "cache"
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("SINGLETRACK_CACHE_DIR", str(root))
    monkeypatch.setattr(_jit, "_REFUSED", [False])
    shared.chmod(0o777)  # anyone could rename cache/ and put their own in its place
    _refused("shared can be written by its group or others")
    shared.chmod(0o1777)  # like /tmp: no one but the owner renames an entry
    assert _jit.cache_folder() == _digest_folder(root.resolve())


def _child(cache: Path, mods: Path) -> subprocess.CompletedProcess:
    """A fresh process that compiles (or loads) the tiny function from ``cache`` and prints
    its result and its number of cache hits."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "src"), str(mods)]))
    env.pop("NUMBA_CACHE_DIR", None)
    env["SINGLETRACK_CACHE_DIR"] = str(cache)
    code = "import tiny_mod as m; print(m.add_one(1.0)); print(sum(m.add_one.stats.cache_hits.values()))"
    return subprocess.run(
        [sys.executable, "-W", "default", "-c", code], capture_output=True, text=True, env=env, timeout=300
    )


class _Planted:
    """A pickle that, when loaded, creates the file ``marker`` (what a planted pickle could do)."""

    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _plant_index(cache: Path, marker: Path) -> Path:
    (index,) = cache.rglob("tiny_mod.add_one-*.nbi")
    index.write_bytes(pickle.dumps(_Planted(marker)))
    return index


@pytest.fixture
def tiny(tmp_path):
    """The tiny module, compiled once into a fresh cache (and loaded from it in a second process)."""
    mods = tmp_path / "mods"
    mods.mkdir()
    (mods / "tiny_mod.py").write_text(TINY, encoding="utf-8")
    cache = tmp_path / "cache"
    first = _child(cache, mods)
    assert first.returncode == 0, first.stderr
    assert first.stdout.split() == ["2.0", "0"], first.stdout
    second = _child(cache, mods)
    assert second.stdout.split() == ["2.0", "1"], second.stdout + second.stderr  # the normal path caches
    return cache, mods


def test_a_planted_pickle_of_our_own_runs_the_control(tiny, tmp_path):
    """The control: the planted index, were it ours, would run (so the test below can fail)."""
    cache, mods = tiny
    marker = tmp_path / "ran"
    _plant_index(cache, marker)
    r = _child(cache, mods)
    assert r.returncode == 0, r.stderr
    assert marker.exists()


@needs_root
def test_a_planted_pickle_of_another_user_never_runs(tiny, tmp_path):
    cache, mods = tiny
    marker = tmp_path / "ran"
    index = _plant_index(cache, marker)
    os.chown(index, OTHER_UID, -1)
    r = _child(cache, mods)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["2.0", "0"], r.stdout
    assert not marker.exists()
    assert f"is owned by uid {OTHER_UID}" in r.stderr and "compiled without it" in r.stderr


@needs_root
def test_a_pickle_planted_after_the_check_is_not_loaded(tiny, tmp_path):
    """The per-load check: a file that appears after import (when the folder was found clean)."""
    cache, mods = tiny
    marker = tmp_path / "ran"
    (index,) = cache.rglob("tiny_mod.add_one-*.nbi")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "src"), str(mods)]), SINGLETRACK_CACHE_DIR=str(cache))
    env.pop("NUMBA_CACHE_DIR", None)
    code = (
        "import os, pickle, sys; from singletrack import _jit; assert _jit.CACHE_FOLDER is not None; "
        f"index = {str(index)!r}; open(index, 'wb').write(sys.stdin.buffer.read()); os.chown(index, {OTHER_UID}, -1); "
        "import tiny_mod as m; print(m.add_one(1.0)); print(sum(m.add_one.stats.cache_hits.values()))"
    )
    r = subprocess.run(
        [sys.executable, "-W", "default", "-c", code],
        input=pickle.dumps(_Planted(marker)),
        capture_output=True,
        env=env,
        timeout=300,
    )
    out, err = r.stdout.decode(), r.stderr.decode()
    assert r.returncode == 0, err
    assert out.split() == ["2.0", "0"], out
    assert not marker.exists()
    assert "is owned by uid" in err


def _python_files(folder: str, names: list[str]) -> list[str]:
    return [n for n in names if not (Path(folder) / n).is_dir() and not n.endswith(".py")]


def test_a_kernels_key_changes_with_an_edit_of_what_it_imports_only(tmp_path):
    """Each module's cache folder is keyed on the sources it can reach through its imports: an
    edit there gives a new key, an edit of a module outside (fit/, motion/, batch/ for the
    simulation loops) leaves it, so that kernel is not compiled again."""
    pkg = tmp_path / "singletrack"
    shutil.copytree(_jit.PACKAGE, pkg, ignore=_python_files)
    simulation = pkg / "simulation.py"
    batch = pkg / "batch" / "kernels.py"
    reached = {p.relative_to(pkg).as_posix() for p in _jit.import_closure(simulation, pkg)}
    assert {"vehicle.py", "model.py", "physics/pac2002.py", "signals.py", "params.py", "_jit.py"} <= reached
    assert not [n for n in reached if n.split("/")[0] in ("fit", "motion", "batch", "gym", "realtime", "drive")]
    before = {m: _jit.source_digest(m, pkg) for m in (simulation, batch)}

    def edit(name: str) -> dict[Path, str]:
        path = pkg / name
        text = path.read_text(encoding="utf-8")
        path.write_text(text + "\n# an edit\n", encoding="utf-8")
        after = {m: _jit.source_digest(m, pkg) for m in before}
        path.write_text(text, encoding="utf-8")
        return after

    for outside in ("fit/__init__.py", "motion/__init__.py", "batch/kernels.py", "cli.py"):
        assert edit(outside)[simulation] == before[simulation], outside
    assert edit("batch/kernels.py")[batch] != before[batch]
    for inside in ("vehicle.py", "physics/tyre.py", "signals.py", "model.py", "simulation.py"):
        after = edit(inside)
        assert after[simulation] != before[simulation], inside
        assert after[batch] != before[batch], inside  # the batch runs the simulation loop
    assert {m: _jit.source_digest(m, pkg) for m in before} == before  # the edits were undone
