"""No file of the repository points outside it: no citation of the team's contract files
(the team's folder beside the checkout, its contract file, "SPEC <section>") and no Markdown link that leaves the tree.
The docs pages in docs/reference/ are what code and docs cite instead."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_TEAM = "sha" + "red"  # spelled in two parts so that this file does not match itself
FORBIDDEN = re.compile(r"\.\./" + _TEAM + r"|" + _TEAM + r"/SPEC|\bSPEC\s*§?\s*\d")
#: this file names the patterns; fixture folders of tests may hold foreign text on purpose
EXEMPT = ("tests/test_repo_self_contained.py", "tests/fixtures/", "tests/data/")
LINK = re.compile(r"\]\((?P<target>[^)\s#]+)(?:#[^)\s]*)?\)")


def tracked_text_files() -> list[Path]:
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True, timeout=60).stdout
        names = [n for n in out.decode().split("\0") if n]
    except (OSError, subprocess.CalledProcessError):
        pytest.fail(
            "not a git checkout: this test reads git's list of tracked files (run it in a clone)", pytrace=False
        )
    files = []
    for name in names:
        if name.startswith(EXEMPT):
            continue
        path = ROOT / name
        try:
            path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, FileNotFoundError, IsADirectoryError):
            continue
        files.append(path)
    return files


def test_no_file_cites_the_team_contract():
    hits = []
    for path in tracked_text_files():
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if FORBIDDEN.search(line):
                hits.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()[:100]}")
    assert not hits, f"{len(hits)} lines point outside the repository:\n" + "\n".join(hits[:40])


def test_markdown_links_stay_inside_the_repository():
    hits = []
    for path in tracked_text_files():
        if path.suffix != ".md":
            continue
        for m in LINK.finditer(path.read_text(encoding="utf-8")):
            target = m.group("target")
            if re.match(r"[a-z]+:", target):  # http:, https:, mailto:
                continue
            resolved = (path.parent / target).resolve()
            if not resolved.is_relative_to(ROOT) or not resolved.exists():
                hits.append(f"{path.relative_to(ROOT)}: {target}")
    assert not hits, "links that leave the repository or lead nowhere:\n" + "\n".join(hits)


def test_the_pattern_catches_what_it_should():
    assert FORBIDDEN.search("see SPEC 4.6") and FORBIDDEN.search(f"[x](../{_TEAM}/SPEC.md)")
    assert FORBIDDEN.search(f"{_TEAM}/SPEC.md") and FORBIDDEN.search("(SPEC 2)")
    assert not FORBIDDEN.search("docs/reference/equations.md#brakes") and not FORBIDDEN.search("spec_from_file")
