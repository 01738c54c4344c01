"""Files that are there complete or not at all."""

from __future__ import annotations

import os
import tomllib
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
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
