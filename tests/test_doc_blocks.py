"""Every ```python and ```bash/```sh/```shell block of README.md and docs/**/*.md runs.

Per Markdown file, one child process runs its blocks in document order in a temporary folder
that links the repository's top-level entries (so ``benchmarks/...`` and ``examples/...`` paths
work and outputs land in the temporary folder): python blocks share one namespace (with
``__name__ == "__main__"``), shell blocks run with ``bash -euo pipefail`` and ``singletrack`` on
PATH. Each block has a time limit. A block that is not meant to run is fenced ``text`` or ``console``.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RUN_LANGS = {"python": "python", "bash": "shell", "sh": "shell", "shell": "shell"}
FENCE = re.compile(r"^(?P<indent>[ \t]*)```(?P<lang>[\w+-]*)[^\n]*\n(?P<code>.*?)^(?P=indent)```[ \t]*$", re.M | re.S)
BLOCK_TIMEOUT_S = 180

RUNNER = r"""
import json, signal, subprocess, sys, traceback

blocks = json.load(open(sys.argv[1], encoding="utf-8"))


def _alarm(signum, frame):
    raise TimeoutError("block ran longer than its time limit")


if __name__ == "__main__":
    namespace = {"__name__": "__main__"}
    signal.signal(signal.SIGALRM, _alarm)
    for b in blocks:
        where = f"{b['file']}:{b['line']}"
        print(f"=== {b['kind']} block at {where}", flush=True)
        if b["kind"] == "python":
            signal.alarm(b["timeout"])
            try:
                exec(compile(b["code"], where, "exec"), namespace)
            except BaseException:
                traceback.print_exc()
                print(f"FAILED: python block at {where}", file=sys.stderr, flush=True)
                sys.exit(1)
            finally:
                signal.alarm(0)
        else:
            try:
                r = subprocess.run(["bash", "-euo", "pipefail", "-c", b["code"]], timeout=b["timeout"])
            except subprocess.TimeoutExpired:
                print(f"FAILED: shell block at {where} timed out", file=sys.stderr, flush=True)
                sys.exit(1)
            if r.returncode != 0:
                print(f"FAILED: shell block at {where} exit status {r.returncode}", file=sys.stderr, flush=True)
                sys.exit(1)
        sys.stdout.flush()
"""


def doc_files() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def blocks_of(path: Path) -> list[dict]:
    text = path.read_text(encoding="utf-8")
    out = []
    for m in FENCE.finditer(text):
        kind = RUN_LANGS.get(m.group("lang").lower())
        if kind is None:
            continue
        line = text.count("\n", 0, m.start()) + 2
        code = textwrap.dedent(m.group("code"))
        out.append({"file": str(path.relative_to(ROOT)), "line": line, "kind": kind, "code": code})
    return out


def _sandbox(tmp_path: Path) -> dict[str, str]:
    """Link the repository's top-level entries into ``tmp_path``; a bin folder with singletrack first on PATH."""
    for entry in ROOT.iterdir():
        if entry.name.startswith(".") or entry.name in ("results", "report", "site"):
            continue
        (tmp_path / entry.name).symlink_to(entry)
    bin_dir = tmp_path.parent / f"{tmp_path.name}-bin"
    bin_dir.mkdir()
    for name, target in (("singletrack", "-m singletrack.cli"), ("python", ""), ("python3", "")):
        script = bin_dir / name
        script.write_text(f'#!/bin/sh\nexec "{sys.executable}" {target} "$@"\n')
        script.chmod(0o755)
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(bin_dir), str(Path(sys.executable).parent), env.get("PATH", "")])
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env["MPLBACKEND"] = "Agg"
    return env


FILES_WITH_BLOCKS = [p for p in doc_files() if blocks_of(p)]


@pytest.mark.slow
@pytest.mark.parametrize("doc", FILES_WITH_BLOCKS, ids=lambda p: str(p.relative_to(ROOT)))
def test_blocks_run(doc, tmp_path):
    work = tmp_path / "work"
    work.mkdir()
    env = _sandbox(work)
    blocks = [dict(b, timeout=BLOCK_TIMEOUT_S) for b in blocks_of(doc)]
    (tmp_path / "blocks.json").write_text(json.dumps(blocks), encoding="utf-8")
    (tmp_path / "run_blocks.py").write_text(RUNNER, encoding="utf-8")
    r = subprocess.run(
        [sys.executable, str(tmp_path / "run_blocks.py"), str(tmp_path / "blocks.json")],
        cwd=work,
        env=env,
        capture_output=True,
        text=True,
        timeout=BLOCK_TIMEOUT_S * len(blocks) + 60,
    )
    assert r.returncode == 0, f"{r.stdout[-4000:]}\n{r.stderr[-6000:]}"


def test_the_extractor_finds_each_kind_and_skips_text_fences(tmp_path):
    md = tmp_path / "x.md"
    md.write_text(
        "# t\n\n```python\nx = 1\n```\n\n```text\nnot run\n```\n\n- item\n\n  ```bash\n  echo hi\n  ```\n"
        "\n```console\n$ singletrack serve\n```\n\n```sh\ntrue\n```\n",
        encoding="utf-8",
    )
    orig = ROOT
    try:
        globals()["ROOT"] = tmp_path
        found = blocks_of(md)
    finally:
        globals()["ROOT"] = orig
    assert [(b["kind"], b["code"], b["line"]) for b in found] == [
        ("python", "x = 1\n", 4),
        ("shell", "echo hi\n", 14),
        ("shell", "true\n", 22),
    ]


def test_there_are_blocks_to_run():
    kinds = {b["kind"] for p in doc_files() for b in blocks_of(p)}
    assert kinds == {"python", "shell"}
