"""The suite's warm starter (tests/warm_start.py) runs a program as ``python`` does: each check
runs the same command warm and with the plain interpreter and compares what the program saw and
did, and checks that the warm one really ran in the starter (numba already imported)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from warm_start import ADDRESS_VARIABLE, WarmStarter

PROBE = """
import json, os, sys
warm = "numba" in sys.modules
data = sys.stdin.read()
print(json.dumps({"argv": sys.argv, "path0": sys.path[0], "name": __name__, "file": globals().get("__file__"),
                  "cwd": os.getcwd(), "marker": os.environ.get("PROBE_MARKER"), "stdin": data, "warm": warm}))
print("to stderr", file=sys.stderr)
sys.exit(int(os.environ.get("PROBE_STATUS", "0")))
"""


def _both(warm_start, args, cwd, env_extra=None, stdin=""):
    env = dict(os.environ, PROBE_MARKER="m1", **(env_extra or {}))
    command = [sys.executable, *args]
    kw = dict(cwd=cwd, input=stdin, capture_output=True, text=True, timeout=120)
    warm = subprocess.run(warm_start.command(command), env=warm_start.environment(env), **kw)
    plain = subprocess.run(command, env=env, **kw)
    return warm, plain


def _seen(r):
    return json.loads(r.stdout.splitlines()[0])


@pytest.mark.parametrize("form", ["-c", "-m", "script"])
def test_the_program_sees_what_python_would_give_it(form, warm_start, tmp_path):
    (tmp_path / "probe_mod.py").write_text(PROBE)
    (tmp_path / "sub").mkdir()
    script = tmp_path / "sub" / "probe.py"
    script.write_text(PROBE)
    args = {"-c": ["-c", PROBE, "a1", "--b"], "-m": ["-m", "probe_mod", "a1", "--b"], "script": ["sub/probe.py", "a1"]}
    warm, plain = _both(warm_start, args[form], tmp_path, {"PROBE_STATUS": "3"}, stdin="in\nput")
    assert (warm.returncode, plain.returncode) == (3, 3)
    seen_warm, seen_plain = _seen(warm), _seen(plain)
    assert seen_warm.pop("warm") and not seen_plain.pop("warm")
    assert seen_warm == seen_plain
    assert seen_plain["stdin"] == "in\nput" and seen_plain["marker"] == "m1" and seen_plain["name"] == "__main__"
    assert warm.stderr == plain.stderr == "to stderr\n"


@pytest.mark.parametrize(
    "code, status",
    [
        ("raise SystemExit('a message')", 1),
        ("raise ValueError('boom')", 1),
        ("import os, signal; os.kill(os.getpid(), signal.SIGTERM)", -signal.SIGTERM),
        ("import atexit; atexit.register(print, 'at exit'); print('body')", 0),
    ],
)
def test_exit_status_and_what_the_interpreter_prints_at_exit(code, status, warm_start, tmp_path):
    warm, plain = _both(warm_start, ["-c", code], tmp_path)
    assert warm.returncode == plain.returncode == status
    assert warm.stdout == plain.stdout
    assert warm.stderr.strip().splitlines()[-1:] == plain.stderr.strip().splitlines()[-1:]


def _sleeping_program(warm_start, cwd, first=""):
    """A warm program that runs ``first``, prints its pid and sleeps: its client, and the program's pid."""
    code = first + "import os, time; print(os.getpid(), flush=True); time.sleep(120)"
    command = warm_start.command([sys.executable, "-c", code])
    proc = subprocess.Popen(command, env=warm_start.environment(), stdout=subprocess.PIPE, text=True, cwd=cwd)
    assert proc.stdout is not None
    pid = int(proc.stdout.readline())
    proc.stdout.close()
    assert pid != proc.pid
    return proc, pid


def test_a_signal_to_the_client_reaches_the_program(warm_start, tmp_path):
    """The program's own handler answers the client's SIGTERM (its exit status 7 is the client's)."""
    handler = "import signal, sys; signal.signal(signal.SIGTERM, lambda *_: sys.exit(7))\n"
    proc, pid = _sleeping_program(warm_start, tmp_path, handler)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=30) == 7
    _gone(pid)
    proc, pid = _sleeping_program(warm_start, tmp_path)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=30) == -signal.SIGTERM
    _gone(pid)


def test_a_killed_client_takes_its_program_with_it(warm_start, tmp_path):
    proc, pid = _sleeping_program(warm_start, tmp_path)
    proc.kill()
    proc.wait(timeout=30)
    _gone(pid)


def _gone(pid: int, within_s: float = 30.0) -> None:
    end = time.monotonic() + within_s
    while time.monotonic() < end:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return
        time.sleep(0.05)
    raise AssertionError(f"process {pid} still runs {within_s} s after its client ended")


def test_another_interpreter_environment_or_flags_run_the_plain_python(warm_start, tmp_path):
    """A variable read at import (the JIT switch) or an interpreter flag cannot be given to a
    process that has started: the plain interpreter runs, and the program sees both."""
    env = warm_start.environment()
    code = "import sys; from singletrack._jit import JIT_ENABLED; print(JIT_ENABLED, sys.warnoptions)"
    switched = subprocess.run(
        warm_start.command([sys.executable, "-c", code]),
        env={**env, "SINGLETRACK_JIT": "0"},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert switched.returncode == 0 and switched.stdout.split() == ["False", "[]"], switched.stderr
    flagged = subprocess.run(
        warm_start.command([sys.executable, "-W", "error", "-c", code]),
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert flagged.returncode == 0 and flagged.stdout.split() == ["True", "['error']"], flagged.stderr


def test_each_run_has_its_own_random_state(warm_start, tmp_path):
    code = "import random, numpy as np; print(random.random(), np.random.random())"
    env = warm_start.environment()
    outs = {
        subprocess.run(
            warm_start.command([sys.executable, "-c", code]), env=env, capture_output=True, text=True, timeout=60
        ).stdout
        for _ in range(3)
    }
    assert len(outs) == 3


def test_no_starter_there_runs_the_plain_python(tmp_path):
    code = "import sys; print('numba' in sys.modules)"
    env = dict(os.environ, **{ADDRESS_VARIABLE: str(tmp_path / "nothing.sock")})
    r = subprocess.run(
        WarmStarter.command([sys.executable, "-c", code]), env=env, capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 0 and r.stdout == "False\n", r.stderr
    with pytest.raises(ValueError, match="this interpreter"):
        WarmStarter.command(["python3", "-c", code])


def test_the_starter_is_one_process_per_interpreter_environment(tmp_path):
    starter = WarmStarter(tmp_path)
    try:
        a = starter.environment(dict(os.environ))[ADDRESS_VARIABLE]
        b = starter.environment(dict(os.environ, PROBE_MARKER="not read at start"))[ADDRESS_VARIABLE]
        assert a == b and Path(a).exists()
        seeded = starter.environment(dict(os.environ, PYTHONHASHSEED="0"))
        assert seeded[ADDRESS_VARIABLE] != a
        code = "import sys; print('numba' in sys.modules, sys.flags.hash_randomization)"
        r = subprocess.run(
            starter.command([sys.executable, "-c", code]), env=seeded, capture_output=True, text=True, timeout=60
        )
        assert r.stdout.split() == ["True", "0"], r.stderr
    finally:
        starter.close()


def test_a_module_the_starter_imported_runs_as_main_without_a_warning(warm_start, tmp_path):
    """The starter has imported singletrack.cli; ``-m singletrack.cli`` must still run it afresh
    as ``__main__`` (runpy warns on stderr when a module it runs is imported already)."""
    warm, plain = _both(warm_start, ["-m", "singletrack.cli", "scenarios"], tmp_path)
    assert warm.returncode == plain.returncode == 0
    assert warm.stdout == plain.stdout and "test1" in plain.stdout
    assert warm.stderr == plain.stderr == ""
