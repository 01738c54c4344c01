"""Names that become file names: a scenario's ``name`` is the stem of ``<name>.csv``
and of the figures, so it is restricted to a safe set, and every writer builds its
paths through :func:`output_path` (which checks again: a ``Scenario`` made in Python
never passed the file check).

Allowed: ASCII letters, digits, ``_``, ``-`` and ``.``; not starting with a dot; 1 to
64 characters. That rules out path separators, ``..``, absolute paths, hidden files,
spaces, control characters and bidirectional-text controls (which can make a file
name read differently from what it is).
"""

from __future__ import annotations

import re
from pathlib import Path

from .errors import ScenarioError

MAX_NAME_LENGTH = 64
_SAFE = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9_.-]*")
ALLOWED = f"1 to {MAX_NAME_LENGTH} ASCII letters, digits, '_', '-' or '.', not starting with '.'"


def name_problem(name: object) -> str | None:
    """Why ``name`` cannot name an output file, or None."""
    if not isinstance(name, str):
        return f"must be a string of {ALLOWED}"
    if not 1 <= len(name) <= MAX_NAME_LENGTH or _SAFE.fullmatch(name) is None:
        return f"allowed: {ALLOWED}"
    return None


def check_name(label: str, key: str, name: object) -> str:
    """``name`` if it is safe, else a one-line ScenarioError naming ``label: key``."""
    problem = name_problem(name)
    if problem is not None:
        raise ScenarioError(f"{label}: {key} = {ascii(name)}: {problem}")
    return name  # type: ignore[return-value]


def output_path(folder: str | Path, name: str, suffix: str) -> Path:
    """``folder / (name + suffix)`` for a checked ``name``; ``suffix`` is the writer's own."""
    check_name("output", "name", name)
    return Path(folder) / f"{name}{suffix}"
