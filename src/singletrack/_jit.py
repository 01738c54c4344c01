"""The one place numba is touched.

``jit`` compiles a plain numeric function with numba (nopython, cached) unless
the environment variable ``SINGLETRACK_JIT`` is ``0``; then the very same
function runs as plain Python. The compiled and the plain path are therefore
one source.

Cache: numba keys a cached function on its own file only, so a loop compiled
in one module would keep running old physics after an edit in another. We
therefore put the cache in a folder named after a digest of every source file
compiled code can depend on (and the numba and Python versions): any edit
gives a fresh folder. The folder lies under ``$NUMBA_CACHE_DIR`` if set, else under
``$SINGLETRACK_CACHE_DIR`` or the user cache (``$XDG_CACHE_HOME`` or
``~/.cache``)/singletrack, so a read-only package folder is no problem. If no
folder is writable, or caching fails anyway, we compile without a cache:
importing never fails because of it.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

JIT_ENABLED = os.environ.get("SINGLETRACK_JIT", "1") != "0"


#: Modules read at compile time without importing ``_jit`` (enums used as constants).
COMPILE_TIME_MODULES = ("signals.py", "params.py")


def source_digest() -> str:
    """Digest of the sources compiled code can depend on (every module that
    uses ``_jit``, and the enum modules), numba's and Python's versions."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha1()
    for path in sorted(root.rglob("*.py")):
        text = path.read_bytes()
        if b"_jit" not in text and path.name not in COMPILE_TIME_MODULES:
            continue
        h.update(path.relative_to(root).as_posix().encode())
        h.update(text)
    try:
        import numba

        h.update(numba.__version__.encode())
    except ImportError:  # pragma: no cover
        pass
    h.update(sys.version.encode())
    return h.hexdigest()[:16]


def cache_folder() -> Path | None:
    """The writable cache folder for this exact source, or None."""
    base = os.environ.get("NUMBA_CACHE_DIR") or os.environ.get("SINGLETRACK_CACHE_DIR")
    if base:
        root = Path(base)
    else:
        xdg = os.environ.get("XDG_CACHE_HOME")
        root = (Path(xdg) if xdg else Path.home() / ".cache") / "singletrack"
    folder = root / f"numba-{source_digest()}"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / ".write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError:
        return None
    return folder


if JIT_ENABLED:
    import numba

    CACHE_FOLDER = cache_folder()
    if CACHE_FOLDER is not None:
        numba.config.CACHE_DIR = str(CACHE_FOLDER)

    def _compile(func, **options):
        if CACHE_FOLDER is not None:
            try:
                return numba.njit(cache=True, error_model="numpy", **options)(func)
            except Exception:  # pragma: no cover - cache locator problems
                pass
        return numba.njit(cache=False, error_model="numpy", **options)(func)

    def jit(func):
        return _compile(func, fastmath=False)

    def jit_parallel(func):
        return _compile(func, parallel=True)

    def jit_inline(func):
        """A phase of the vehicle step: inlined into its caller at numba IR level, so the
        step compiles to one function however it is split."""
        return _compile(func, fastmath=False, forceinline=True, _nrt=False)

    prange = numba.prange
else:
    CACHE_FOLDER = None

    def jit(func):
        return func

    jit_parallel = jit
    jit_inline = jit
    prange = range
