"""Reading and writing files: the one "built-in name or path" loader of vehicles, scenarios,
tracks, tyres and platforms, text and TOML read with one-line errors, and files that are
there complete or not at all."""

from __future__ import annotations

import os
import tomllib
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from importlib import resources
from pathlib import Path


@contextmanager
def replaced_when_complete(path: str | Path) -> Iterator[Path]:
    """A hidden temporary name beside ``path`` to write to; renamed to ``path`` when the
    block ends without an error (so a full disk or a kill never leaves a file cut
    short, and an older complete file stays until the new one is complete); removed
    on an error."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}-{uuid.uuid4().hex[:8]}.tmp")
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise


def read_text(path: Path, label: str, error: Callable[[str], Exception]) -> str:
    """A text file as UTF-8 (a leading byte-order mark is accepted); ``error(message)``
    names the file and the first byte that is not UTF-8."""
    data = Path(path).read_bytes()
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise error(
            f"{label}: not UTF-8 text (byte {data[exc.start : exc.start + 1]!r} at offset {exc.start}, line {line}); "
            "save the file as UTF-8"
        ) from None


def parse_toml(text: str, label: str, error: Callable[[str], Exception]) -> dict:
    """``tomllib.loads`` whose every failure is ``error(one line naming label)``."""
    try:
        return tomllib.loads(text.removeprefix("\ufeff"))
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{label}: not valid TOML: {exc}") from None
    except RecursionError:
        raise error(f"{label}: not valid TOML here: arrays or tables nested too deeply") from None


def builtin_names(folder: str, suffix: str = ".toml") -> list[str]:
    """The built-in names in the package's ``data/<folder>``: its ``*<suffix>`` files, sorted."""
    files = (resources.files("singletrack") / "data" / folder).iterdir()
    return sorted(f.name[: -len(suffix)] for f in files if f.name.endswith(suffix))


def builtin_text(folder: str, name: str, suffix: str = ".toml") -> str:
    """The text of the built-in ``data/<folder>/<name><suffix>``."""
    return (resources.files("singletrack") / "data" / folder / f"{name}{suffix}").read_text(encoding="utf-8")


def builtin_or_path_text(
    kind: str,
    folder: str,
    name: str,
    error: Callable[[str], Exception],
    suffix: str = ".toml",
    tag: str = "",
) -> tuple[str, str, Path | None]:
    """``(text, label, folder of the file)`` of the built-in ``kind`` called ``name``, else of
    the file at path ``name`` (a built-in name wins; a built-in has no folder, None).
    ``error(message)`` is raised with one line naming the built-ins when it is neither;
    ``label`` names the source in later messages: ``<built-in {tag}{name}>`` or the path."""
    names = builtin_names(folder, suffix)
    if name in names:
        return builtin_text(folder, name, suffix), f"<built-in {tag}{name}>", None
    path = Path(name)
    if not path.is_file():
        raise error(f"{kind} '{name}': not a built-in {kind} ({', '.join(names)}) and no such file")
    label = str(path)
    return read_text(path, label, error), label, path.parent


def builtin_or_path_toml(
    kind: str, folder: str, name: str, error: Callable[[str], Exception], tag: str = ""
) -> tuple[dict, str, Path | None]:
    """``(table, label, folder of the file)`` of a built-in or a TOML file at a path, as
    :func:`builtin_or_path_text` finds it; every failure is ``error(one line)``."""
    text, label, base_dir = builtin_or_path_text(kind, folder, name, error, tag=tag)
    return parse_toml(text, label, error), label, base_dir
