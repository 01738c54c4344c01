"""The one place numba is touched.

``jit`` compiles a plain numeric function with numba (nopython, cached) unless
the environment variable ``SINGLETRACK_JIT`` is ``0``; then the very same
function runs as plain Python. The compiled and the plain path are therefore
one source. ``make_kernel`` builds a loop once per model step (docs/performance.md).

Cache: numba keys a cached function on its own file only, so a loop compiled
in one module would keep running old physics after an edit in another. We
therefore put each function's cache in a folder named after a digest of the
source files its module can reach (its static imports within the package, read
from its text, followed to the end; the enum modules read at compile time; the
numba and Python versions): an edit of any of them gives a fresh folder, and an
edit elsewhere (fit/, motion/, batch/ for Simulator's kernel) leaves it alone.
The folders lie under ``$NUMBA_CACHE_DIR`` if set, else under
``$SINGLETRACK_CACHE_DIR`` or the user cache (``$XDG_CACHE_HOME`` or
``~/.cache``)/singletrack, so a read-only package folder is no problem. If no
folder is writable, or caching fails anyway, we compile without a cache:
importing never fails because of it. A cache file is a pickle that runs code
when loaded, so a folder or file on the way that another user owns or can write
means no cache either (``distrust``; one warning).
"""

from __future__ import annotations

import functools
import hashlib
import logging
import os
import re
import stat
import sys
import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import TextIO

JIT_ENABLED = os.environ.get("SINGLETRACK_JIT", "1") != "0"


#: Modules read at compile time without importing ``_jit`` (enums used as constants).
COMPILE_TIME_MODULES = ("signals.py", "params.py")

PACKAGE = Path(__file__).resolve().parent


def _module_path(dotted: str, package: Path) -> Path | None:
    """The file of module ``dotted`` (``singletrack.x.y``) within ``package``, or None."""
    parts = dotted.split(".")
    if parts[0] != package.name:
        return None
    base = package.joinpath(*parts[1:])
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if len(parts) > 1 and candidate.is_file():
            return candidate
    return None


def _imports(path: Path, package: Path) -> frozenset[Path]:
    """The package's modules that ``path`` imports anywhere in its text (relative or absolute)."""
    st = path.stat()
    return _imports_of(path, package, st.st_mtime_ns, st.st_size)


_FROM_IMPORT = re.compile(r"^[ \t]*from[ \t]+(\.*)([\w.]*)[ \t]+import[ \t]+(\([^)]*\)|[^\n#]*)", re.M)
_IMPORT = re.compile(r"^[ \t]*import[ \t]+([^\n#;]*)", re.M)


def _names(text: str) -> list[str]:
    """``a, b as c`` or ``(a,\n b)`` -> ["a", "b"]."""
    return [part.split()[0] for part in text.strip("() \t\n").replace("\n", " ").split(",") if part.split()]


@functools.cache
def _imports_of(path: Path, package: Path, mtime_ns: int, size: int) -> frozenset[Path]:
    """:func:`_imports`, read once per version of the file: every import statement at the start
    of a line, nested ones too (a line of a docstring that reads like one counts as well: more
    sources in the digest, never fewer)."""
    text = path.read_text(encoding="utf-8", errors="replace")
    if path.is_relative_to(package):
        rel = path.relative_to(package).with_suffix("").parts
        here = [package.name, *rel[:-1]]  # the package the module is in
    else:
        here = []
    targets: list[tuple[str, list[str]]] = [(name, []) for m in _IMPORT.finditer(text) for name in _names(m.group(1))]
    for m in _FROM_IMPORT.finditer(text):
        dots, module, names = len(m.group(1)), m.group(2), _names(m.group(3))
        if dots:
            base = here[: len(here) - dots + 1] if dots <= len(here) else []
            if not base:
                continue
            module = ".".join([*base, *([module] if module else [])])
        targets.append((module, names))
    found: set[Path] = set()
    for dotted, names in targets:
        module_file = _module_path(dotted, package)
        submodules = [_module_path(f"{dotted}.{n}", package) for n in names]
        found.update(m for m in submodules if m is not None)
        if module_file is not None and (not names or any(m is None for m in submodules)):
            found.add(module_file)
    return frozenset(m.resolve() for m in found)


def import_closure(path: Path, package: Path = PACKAGE) -> list[Path]:
    """``path`` and every module of ``package`` it can reach through imports, sorted."""
    seen = {path.resolve()}
    todo = [path.resolve()]
    while todo:
        for module in _imports(todo.pop(), package):
            if module not in seen:
                seen.add(module)
                todo.append(module)
    for name in COMPILE_TIME_MODULES:
        if (package / name).is_file():
            seen.add((package / name).resolve())
    return sorted(seen)


def source_digest(path: Path | None = None, package: Path = PACKAGE) -> str:
    """Digest of what code compiled in module ``path`` can depend on: the sources of
    :func:`import_closure`, numba's and Python's versions. Without ``path``:
    simulation.py's, the module of ``Simulator``'s and ``simulate``'s kernels."""
    path = (package / "simulation.py") if path is None else Path(path)
    h = hashlib.sha1()
    for module in import_closure(path, package):
        name = module.relative_to(package).as_posix() if module.is_relative_to(package) else str(module)
        h.update(name.encode())
        h.update(module.read_bytes())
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


def cache_folder(path: Path | None = None) -> Path | None:
    """The writable cache folder of module ``path`` (default simulation.py) for its exact
    sources (``numba-<source_digest(path)>``), or None.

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
        folder = root / f"numba-{source_digest(path)}"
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


#: The module file of each kernel ``make_kernel`` built, by name (where ``is_cached`` looks).
KERNEL_MODULES: dict[str, Path] = {}


def is_cached(function_name: str) -> bool:
    """Whether ``function_name`` (e.g. ``"run_loop__wheels"``) has compiled code in its sources'
    cache folder (a kernel's module's, else simulation.py's), so that its first call loads it
    (under a second) instead of compiling it (several seconds)."""
    if not JIT_ENABLED:
        return True
    module = KERNEL_MODULES.get(function_name)
    folder = _module_folder(module) if module is not None else CACHE_FOLDER
    if folder is None:
        return False
    return any(folder.rglob(f"*.{function_name}-*.nbi"))


COMPILE_NOTICE = "compiling the model (first run after an install or an edit, 20 to 30 s on 2 cores; cached afterwards)"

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


@functools.cache
def _module_folder(path: Path) -> Path | None:
    """``cache_folder(path)``, looked for once per module and process."""
    return cache_folder(path.resolve())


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

    CACHE_FOLDER = _module_folder(PACKAGE / "simulation.py")

    from numba.core.caching import CompileResultCacheImpl, FunctionCache, _CacheLocator, _SourceFileBackedLocatorMixin

    class _FolderLocator(_SourceFileBackedLocatorMixin, _CacheLocator):
        """Where numba keeps one function's files: under its module's folder (``cache_folder``),
        one subfolder per source folder, as numba names them."""

        def __init__(self, py_func, py_file, folder):
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            self._cache_path = str(folder / self.get_suitable_cache_subpath(py_file))

        def get_cache_path(self):
            return self._cache_path

        @classmethod
        def from_function(cls, py_func, py_file):
            folder = _module_folder(Path(py_file))
            return None if folder is None else cls(py_func, py_file, folder)

    class _CacheImpl(CompileResultCacheImpl):
        _locator_classes = [_FolderLocator]

    class RecoveringCache(FunctionCache):
        """numba's on-disk cache, except that a file that cannot be loaded (truncated,
        corrupted, written by something else) is a miss: it is deleted, the function
        compiled again and the cache rewritten, with one warning per process. A file
        or folder another user owns is never opened (nor overwritten): a miss too."""

        _impl_class = _CacheImpl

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

    def _one_specialisation_per_type(dispatcher):
        """Calls from compiled code compile ``dispatcher`` for the arguments' types, not their
        values: numba would otherwise compile a function once more for each constant a caller
        passes (an axle index 0 or 1, a flag ``True``), each a copy of the function and of
        everything it inlines. A constant still folds away where LLVM inlines the call."""
        resolve = dispatcher.get_call_template

        def get_call_template(args, kws):
            plain = tuple(numba.types.unliteral(a) for a in args)
            return resolve(plain, {k: numba.types.unliteral(v) for k, v in kws.items()})

        dispatcher.get_call_template = get_call_template
        return dispatcher

    def _compile(func, **options):
        if _module_folder(Path(func.__code__.co_filename)) is not None:
            try:
                dispatcher = numba.njit(cache=False, error_model="numpy", **options)(func)
                dispatcher._cache = RecoveringCache(dispatcher.py_func)
                return _one_specialisation_per_type(dispatcher)
            except Exception:  # pragma: no cover - cache locator problems
                pass
        return _one_specialisation_per_type(numba.njit(cache=False, error_model="numpy", **options)(func))

    def jit(func):
        return _compile(func, fastmath=False)

    def jit_parallel(func):
        return _compile(func, parallel=True)

    def freeze(dispatcher) -> None:
        """No new specialisations from now on: a call with other argument types
        (dtype, dimensions, layout) raises TypeError instead of compiling them."""
        dispatcher.disable_compile()

    def jit_inline(func):
        """A small function of the step that plain Python calls too (a gear ratio, a track
        projection): inlined by LLVM into its compiled callers (``alwaysinline``), so the
        step compiles to one function however it is split."""
        return _compile(func, fastmath=False, forceinline=True, _nrt=False)

    def jit_phase(func):
        """A phase of a model's step (``models/``): :func:`jit_inline`, without the CPython
        wrapper numba would build for each (nothing but the step calls a phase; code outside
        it runs one as plain Python through :func:`plain`). Each wrapper is code to lower,
        optimise and generate on a cold start."""
        return _compile(func, fastmath=False, forceinline=True, _nrt=False, no_cpython_wrapper=True)

    prange = numba.prange
    get_thread_id = numba.get_thread_id
    get_num_threads = numba.get_num_threads
    set_num_threads = numba.set_num_threads
    set_parallel_chunksize = numba.set_parallel_chunksize

    def max_threads() -> int:
        """The most threads a parallel kernel may use (numba's ``NUMBA_NUM_THREADS``)."""
        return int(numba.config.NUMBA_NUM_THREADS)

    def make_kernel(build, model_step, name, parallel=False):
        """The loop ``build(model_step)`` (a closure over the model's step: see
        ``model.MODEL_STEPS``) compiled as
        ``name``: its own cache entries, and the name ``is_cached`` and ``compile_notice``
        know it by. ``parallel`` compiles its ``prange`` loops on threads (else they are
        plain loops), so one body serves both."""
        func = build(model_step)
        func.__name__ = func.__qualname__ = name
        KERNEL_MODULES[name] = Path(func.__code__.co_filename)
        return jit_parallel(func) if parallel else jit(func)
else:
    CACHE_FOLDER = None

    def jit(func):
        return func

    jit_parallel = jit
    jit_inline = jit
    jit_phase = jit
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


def plain(func):
    """``func`` as plain Python: how code outside the step runs a phase (:func:`jit_phase`),
    which is compiled for the step only; its calls into compiled functions stay compiled."""
    return getattr(func, "py_func", func)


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
        """The name of model ``model``'s kernel (made now, not compiled: ``is_cached`` then
        knows its module)."""
        self[model]
        return self._name(model)

    def _name(self, model: str) -> str:
        return f"{self.name}__{model}"

    def __getitem__(self, model: str):
        kernel = self._made.get(model)
        if kernel is None:
            kernel = make_kernel(self._build, self._models[model], self._name(model), self._parallel)
            self._made[model] = kernel
        return kernel
