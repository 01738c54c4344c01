"""What the generators in ``tools/`` share: write their files, or with ``--check`` only
compare them and name each one that is out of date (what ``.ci/checks`` runs)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Iterable
from pathlib import Path


def write_or_check(
    tool: str, description: str, targets: Callable[[], Iterable[tuple[Path, str]]], argv: list[str] | None
) -> int:
    """``targets()`` gives (path, new text) pairs; 1 from ``--check`` when one is stale."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--check", action="store_true", help="only compare; exit 1 if a file is out of date")
    args = ap.parse_args(argv)
    pairs = list(targets())
    stale = [path for path, new in pairs if not path.exists() or path.read_text(encoding="utf-8") != new]
    if args.check:
        for path in stale:
            print(f"{path} is out of date: run python tools/{tool}", file=sys.stderr)
        return 1 if stale else 0
    for path, new in pairs:
        path.write_text(new, encoding="utf-8")
    return 0
