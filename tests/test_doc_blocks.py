"""Every ```python and ```bash/```sh/```shell block of README.md and docs/**/*.md runs, as a
user runs it.

Per Markdown file, the blocks run in document order in one temporary folder that links the
repository's top-level entries (a stand-in for the repository's root: ``benchmarks/...`` and
``examples/...`` paths work, and outputs land in the temporary folder). Each python block is
saved as its own file there and run with ``python block.py`` in a process of its own (so it
shares nothing with the blocks before it but the files they wrote, and a process pool needs its
``if __name__ == "__main__":`` guard); each shell block is saved and run with
``bash -euo pipefail``, with ``singletrack`` on PATH. Their ``python`` and ``singletrack``
start warm (tests/warm_start.py: the program runs as ``python`` runs it, without the start of
the interpreter and the model each time). Each block has a time limit. A block that
is not meant to run is fenced ``text`` or ``console``.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from extras_helpers import need
from warm_start import CLIENT, WarmStarter

ROOT = Path(__file__).resolve().parents[1]
RUN_LANGS = {"python": "python", "bash": "shell", "sh": "shell", "shell": "shell"}
FENCE = re.compile(r"^(?P<indent>[ \t]*)```(?P<lang>[\w+-]*)[^\n]*\n(?P<code>.*?)^(?P=indent)```[ \t]*$", re.M | re.S)
BLOCK_TIMEOUT_S = 180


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


def _sandbox(tmp_path: Path, warm: WarmStarter) -> dict[str, str]:
    """Link the repository's top-level entries into ``tmp_path``; a bin folder with singletrack,
    python and python3 first on PATH, each started warm (tests/warm_start.py)."""
    for entry in ROOT.iterdir():
        if entry.name.startswith(".") or entry.name in ("results", "report", "site"):
            continue
        (tmp_path / entry.name).symlink_to(entry)
    bin_dir = tmp_path.parent / f"{tmp_path.name}-bin"
    bin_dir.mkdir()
    for name, target in (("singletrack", "-m singletrack.cli"), ("python", ""), ("python3", "")):
        script = bin_dir / name
        script.write_text(f'#!/bin/sh\nexec "{sys.executable}" -I -S "{CLIENT}" {target} "$@"\n')
        script.chmod(0o755)
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(bin_dir), str(Path(sys.executable).parent), env.get("PATH", "")])
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env["MPLBACKEND"] = "Agg"
    return warm.environment(env)


def run_block(block: dict, work: Path, env: dict[str, str]) -> str | None:
    """Run one block in ``work`` as its own file and process; None if it passed, else why not."""
    where = f"{block['file']}:{block['line']}"
    stem = f"doc_block_{Path(block['file']).stem}_{block['line']}"
    if block["kind"] == "python":
        script = work / f"{stem}.py"
        command = ["python", script.name]
    else:
        script = work / f"{stem}.sh"
        command = ["bash", "-euo", "pipefail", script.name]
    script.write_text(block["code"], encoding="utf-8")
    try:
        r = subprocess.run(command, cwd=work, env=env, capture_output=True, text=True, timeout=BLOCK_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        return f"{block['kind']} block at {where} ran longer than {BLOCK_TIMEOUT_S} s"
    if r.returncode != 0:
        return f"{block['kind']} block at {where}: exit status {r.returncode}\n{r.stdout[-3000:]}\n{r.stderr[-5000:]}"
    return None


FILES_WITH_BLOCKS = [p for p in doc_files() if blocks_of(p)]


@pytest.mark.slow
@pytest.mark.parametrize("doc", FILES_WITH_BLOCKS, ids=lambda p: str(p.relative_to(ROOT)))
def test_blocks_run(doc, tmp_path, warm_start):
    work = tmp_path / "work"
    work.mkdir()
    env = _sandbox(work, warm_start)
    for block in blocks_of(doc):
        failure = run_block(block, work, env)
        assert failure is None, failure


def test_a_block_runs_alone_in_its_own_process(tmp_path, warm_start):
    """Nothing but files passes from one block to the next: a name defined in an earlier block
    is unknown in a later one, a file it wrote is there, and ``__name__`` is ``"__main__"``."""
    work = tmp_path / "work"
    work.mkdir()
    env = _sandbox(work, warm_start)
    first = {"file": "x.md", "line": 1, "kind": "python", "code": "x = 1\nopen('made.txt', 'w').write('hi')\n"}
    second = {
        "file": "x.md",
        "line": 9,
        "kind": "python",
        "code": "assert __name__ == '__main__'\nassert open('made.txt').read() == 'hi'\nprint(x)\n",
    }
    assert run_block(first, work, env) is None
    failure = run_block(second, work, env)
    assert failure is not None and "NameError: name 'x' is not defined" in failure
    shell = {"file": "x.md", "line": 20, "kind": "shell", "code": "false\necho not reached\n"}
    failure = run_block(shell, work, env)
    assert failure is not None and "not reached" not in failure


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


def test_the_docs_build_strictly_and_ci_sees_every_warning(tmp_path):
    """``mkdocs build --strict`` as .ci/checks runs it: without ``--quiet``, which drops the
    WARNING lines that strict mode counts (a broken anchor then passed)."""
    need("mkdocs", "docs")
    checks = (ROOT / ".ci" / "checks").read_text(encoding="utf-8")
    (line,) = [ln for ln in checks.splitlines() if "mkdocs build" in ln and not ln.lstrip().startswith("#")]
    assert "--strict" in line and "--quiet" not in line and " -q" not in line, line
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    r = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0 and "WARNING" not in r.stderr + r.stdout, r.stderr[-4000:]
