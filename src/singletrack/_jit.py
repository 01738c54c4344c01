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
importing never fails because of it. A cache file is a pickle that runs code
when loaded, so a folder or file on the way that another user owns or can write
means no cache either (``distrust``; one warning).
"""

from __future__ import annotations

import hashlib
import logging
import os
import stat
import sys
import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import TextIO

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


def _private_folder(folder: Path) -> None:
    """Create ``folder`` (and parents) and make it 0700 when it is ours."""
    folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    st = folder.lstat()
    if hasattr(os, "getuid") and st.st_uid == os.getuid() and stat.S_ISDIR(st.st_mode) and st.st_mode & 0o077:
        folder.chmod(0o700)


def _distrust_ancestor(path: Path, uid: int) -> str | None:
    """Why a folder above the cache root lets another user swap what lies below it, or None.
    Ours or root's, and not writable by others unless sticky (``/tmp``: no one renames our entries)."""
    st = path.stat()
    if st.st_uid not in (uid, 0):
        return f"{path} is owned by uid {st.st_uid}"
    if st.st_mode & 0o022 and not st.st_mode & stat.S_ISVTX:
        return f"{path} can be written by its group or others"
    return None


def _distrust_own(path: Path, uid: int, *, check_mode: bool) -> str | None:
    """Why ``path`` (the root, the digest folder or an entry in it) is not ours alone, or None."""
    st = path.lstat()
    if stat.S_ISLNK(st.st_mode):
        return f"{path} is a symbolic link"
    if st.st_uid != uid:
        return f"{path} is owned by uid {st.st_uid}, not by you (uid {uid})"
    if check_mode and st.st_mode & 0o022:
        return f"{path} can be written by its group or others"
    return None


def distrust(root: Path, folder: Path) -> str | None:
    """Why the cache ``folder`` (``root/numba-<digest>``) may hold code someone else planted, or
    None when it is safe to load from: every folder above the root is ours or root's and not
    writable by others (unless sticky); the root and ``folder`` are ours and written by us alone;
    every entry below ``folder`` is ours and no symbolic link. No checks without ``os.getuid``."""
    if not hasattr(os, "getuid"):
        return None
    uid = os.getuid()
    for parent in reversed(root.parents):
        why = _distrust_ancestor(parent, uid)
        if why:
            return why
    for path in (root, folder):
        why = _distrust_own(path, uid, check_mode=True)
        if why:
            return why
    for here, dirs, files in os.walk(folder):
        for name in (*dirs, *files):
            why = _distrust_own(Path(here) / name, uid, check_mode=False)
            if why:
                return why
    return None


_REFUSED = [False]


def _refuse(why: str) -> None:
    """Warn once per process that the cache is not used, and why."""
    if not _REFUSED[0]:
        _REFUSED[0] = True
        warnings.warn(
            f"singletrack: the compiled-code cache is not used ({why}); the code is compiled without it",
            RuntimeWarning,
            stacklevel=3,
        )


def cache_folder() -> Path | None:
    """The writable cache folder for this exact source, or None.

    The default root (``$XDG_CACHE_HOME`` or ``~/.cache``)/singletrack is made
    private (0700), like each ``numba-<digest>`` folder in it. A root named by
    ``$SINGLETRACK_CACHE_DIR`` or ``$NUMBA_CACHE_DIR`` is left as it is. Either way
    the folder is used only if ``distrust`` finds nothing (one warning, else): whoever
    can write there could run code in this process (see docs/performance.md)."""
    base = os.environ.get("NUMBA_CACHE_DIR") or os.environ.get("SINGLETRACK_CACHE_DIR")
    try:
        if base:
            root = Path(base).expanduser()
            root.mkdir(mode=0o700, parents=True, exist_ok=True)
        else:
            xdg = os.environ.get("XDG_CACHE_HOME")
            root = (Path(xdg) if xdg else Path.home() / ".cache") / "singletrack"
            _private_folder(root)
        root = root.resolve()
        folder = root / f"numba-{source_digest()}"
        _private_folder(folder)
        why = distrust(root, folder)
        if why:
            _refuse(why)
            return None
        probe = folder / ".write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError:
        return None
    return folder


def is_cached(function_name: str) -> bool:
    """Whether ``function_name`` (e.g. ``"run_loop__wheels"``) has compiled code in this source's cache,
    so that its first call loads it (under a second) instead of compiling it (several seconds)."""
    if not JIT_ENABLED:
        return True
    if CACHE_FOLDER is None:
        return False
    return any(CACHE_FOLDER.rglob(f"*.{function_name}-*.nbi"))


COMPILE_NOTICE = "compiling the model (first run after an install or an edit, about 30 s on 2 cores; cached afterwards)"

_NOTICED: set[tuple[str, bool]] = set()


def compile_notice(kernels: Iterable[str], stream: TextIO | None = None) -> bool:
    """Say once per process, before a door's first call, that ``kernels`` must be compiled, when
    one of them has no code in the cache (never with ``SINGLETRACK_JIT=0``): a newcomer otherwise
    waits half a minute in silence. ``stream`` (a CLI door: ``sys.stderr``) gets one line; without
    it (the library) the line is an INFO record of the ``singletrack`` logger, silent unless the
    application configures logging. Returns whether it said so."""
    names = [k for k in kernels if (k, stream is None) not in _NOTICED]
    if not JIT_ENABLED or not names or all(is_cached(k) for k in names):
        return False
    _NOTICED.update((k, stream is None) for k in names)
    if stream is None:
        logging.getLogger("singletrack").info(COMPILE_NOTICE)
    else:
        stream.write(COMPILE_NOTICE + "\n")
        stream.flush()
    return True


_WARNED = [False]


def _foreign_cache_files(cache) -> str | None:
    """Why one function's cache folder, index or data files are not ours alone (see
    ``distrust``), checked again just before numba unpickles them; None when they are."""
    if not hasattr(os, "getuid"):
        return None
    files = cache._cache_file
    folder = Path(files._cache_path)
    stem = files._index_name[: -len(".nbi")]
    for path in (folder, Path(files._index_path), *folder.glob(f"{stem}.*.nbc")):
        try:
            why = _distrust_own(path, os.getuid(), check_mode=False)
        except FileNotFoundError:
            continue
        if why:
            return why
    return None


def _discard_cache_files(cache, exc: BaseException) -> None:
    """Remove one function's index and data files after they failed to load (a
    truncated or corrupted file); warn once per process."""
    files = cache._cache_file  # numba's IndexDataCacheFile: the one place we reach inside
    folder = Path(files._cache_path)
    stem = files._index_name[: -len(".nbi")]
    for path in [Path(files._index_path), *folder.glob(f"{stem}.*.nbc")]:
        try:
            path.unlink()
        except OSError:
            pass
    if not _WARNED[0]:
        _WARNED[0] = True
        warnings.warn(
            f"singletrack: an unreadable file in the compiled-code cache {folder} "
            f"({exc.__class__.__name__}: {str(exc)[:80]}) was discarded; the code is compiled again",
            RuntimeWarning,
            stacklevel=2,
        )


if JIT_ENABLED:
    import numba

    CACHE_FOLDER = cache_folder()
    if CACHE_FOLDER is not None:
        numba.config.CACHE_DIR = str(CACHE_FOLDER)

    from numba.core.caching import FunctionCache

    class RecoveringCache(FunctionCache):
        """numba's on-disk cache, except that a file that cannot be loaded (truncated,
        corrupted, written by something else) is a miss: it is deleted, the function
        compiled again and the cache rewritten, with one warning per process. A file
        or folder another user owns is never opened (nor overwritten): a miss too."""

        def load_overload(self, sig, target_context):
            why = _foreign_cache_files(self)
            if why:
                _refuse(why)
                return None
            try:
                return super().load_overload(sig, target_context)
            except Exception as exc:
                _discard_cache_files(self, exc)
                return None

        def save_overload(self, sig, data):
            if _foreign_cache_files(self):
                return
            try:
                super().save_overload(sig, data)
            except Exception as exc:  # e.g. an unreadable index found while saving
                _discard_cache_files(self, exc)
                try:
                    super().save_overload(sig, data)
                except Exception:  # pragma: no cover - compiled fine, just not cached
                    pass

        def _index_key(self, sig, codegen):
            """numba's key, except that a closure cell holding a function (a kernel's model
            step, see ``make_kernel``) counts by its module and qualified name: numba
            pickles the cell, and a dispatcher pickles differently in every process, which
            would make each process miss and add an entry. The callee's source is in the
            folder's digest already."""
            closure = self._py_func.__closure__
            if closure is None:
                return super()._index_key(sig, codegen)
            cells = tuple(_cell_key(cell.cell_contents) for cell in closure)
            code = hashlib.sha256(self._py_func.__code__.co_code).hexdigest()
            cvars = hashlib.sha256(repr(cells).encode()).hexdigest()
            return (sig, codegen.magic_tuple(), (code, cvars))

    def _cell_key(value):
        """A closure cell's part of the key: a function (compiled or not) by its module and name."""
        if callable(value) and hasattr(value, "__qualname__"):
            return ("function", value.__module__, value.__qualname__)
        return value

    def _compile(func, **options):
        if CACHE_FOLDER is not None:
            try:
                dispatcher = numba.njit(cache=False, error_model="numpy", **options)(func)
                dispatcher._cache = RecoveringCache(dispatcher.py_func)
                return dispatcher
            except Exception:  # pragma: no cover - cache locator problems
                pass
        return numba.njit(cache=False, error_model="numpy", **options)(func)

    def jit(func):
        return _compile(func, fastmath=False)

    def jit_parallel(func):
        return _compile(func, parallel=True)

    def freeze(dispatcher) -> None:
        """No new specialisations from now on: a call with other argument types
        (dtype, dimensions, layout) raises TypeError instead of compiling them."""
        dispatcher.disable_compile()

    def jit_inline(func):
        """A phase of the vehicle step: inlined into its caller at numba IR level, so the
        step compiles to one function however it is split."""
        return _compile(func, fastmath=False, forceinline=True, _nrt=False)

    def jit_inline_ir(func):
        """A thin wrapper, inlined into its caller's numba IR before typing: it is never
        compiled on its own, so it adds no compiled level around what it calls (each level
        around the vehicle step costs the step's optimisation and code generation again)."""
        return _compile(func, inline="always")

    prange = numba.prange
    get_thread_id = numba.get_thread_id
    get_num_threads = numba.get_num_threads
    set_num_threads = numba.set_num_threads
    set_parallel_chunksize = numba.set_parallel_chunksize

    def max_threads() -> int:
        """The most threads a parallel kernel may use (numba's ``NUMBA_NUM_THREADS``)."""
        return int(numba.config.NUMBA_NUM_THREADS)

    def make_kernel(build, model_step, name, parallel=False):
        """The loop ``build(model_step)`` (a closure that calls ``model_step``) compiled as
        ``name``: its own cache entries, and the name ``is_cached`` and ``compile_notice``
        know it by. ``parallel`` compiles its ``prange`` loops on threads (else they are
        plain loops), so one body serves both."""
        func = build(model_step)
        func.__name__ = func.__qualname__ = name
        return jit_parallel(func) if parallel else jit(func)
else:
    CACHE_FOLDER = None

    def jit(func):
        return func

    jit_parallel = jit
    jit_inline = jit
    jit_inline_ir = jit
    prange = range

    def get_thread_id() -> int:
        return 0

    def get_num_threads() -> int:
        return 1

    def max_threads() -> int:
        return 1

    def set_num_threads(n: int) -> None:
        pass

    def set_parallel_chunksize(n: int) -> int:
        return 0

    def make_kernel(build, model_step, name, parallel=False):
        func = build(model_step)
        func.__name__ = func.__qualname__ = name
        return func

    def freeze(dispatcher) -> None:
        pass


class Kernels:
    """One loop body compiled once per model step, each on first use (:func:`make_kernel`):
    ``kernels[model]`` is the kernel of model ``model`` (a key of ``models``), named
    ``<name>__<model>``."""

    def __init__(self, build, name: str, models, parallel: bool = False):
        self._build = build
        self._models = models
        self._parallel = parallel
        self._made: dict[str, object] = {}
        self.name = name

    def kernel_name(self, model: str) -> str:
        return f"{self.name}__{model}"

    def __getitem__(self, model: str):
        kernel = self._made.get(model)
        if kernel is None:
            kernel = make_kernel(self._build, self._models[model], self.kernel_name(model), self._parallel)
            self._made[model] = kernel
        return kernel
