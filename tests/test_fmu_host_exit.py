"""The documented FMU path (docs/fmu.md, "From a fresh clone") in the environment the README
sets up, which has scipy (the test extra): ``fmpy simulate`` of the built FMU must exit 0.

Earlier builds aborted at exit with a corrupted heap (status 134): 3 of 3 runs at first, then
about 1 in 10, 2 in 3 on a fresh CI machine, and FMI 3 still about 1 in 10 after two fixes
(15 of 30 hash seeds, FMI 2 and FMI 3 alike, on the development machine before the third).
The three causes are checked directly below (the slave's globals one reference short; scipy's
libgfortran loaded into the host; the C layer's interpreter state released a second time, in
freed memory, by the C++ exit code), and the documented commands must exit 0 in each of three
runs per FMI version with a result equal to the offline run."""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _env(tmp_path: Path) -> dict[str, str]:
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "singletrack").write_text(f'#!/bin/sh\nexec "{sys.executable}" -m singletrack.cli "$@"\n')
    (bin_dir / "singletrack").chmod(0o755)
    env = dict(os.environ)
    # FMPy's own console script, from the environment running the tests
    env["PATH"] = os.pathsep.join([str(bin_dir), str(Path(sys.executable).parent), env.get("PATH", "")])
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def _sh(cmd: str, cwd: Path, env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["bash", "-euo", "pipefail", "-c", cmd], cwd=cwd, env=env, capture_output=True, text=True, timeout=300
    )


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    """The documented commands' files, once for the file's tests: the FMI 2 and FMI 3 FMUs
    (``car2.fmu``, ``car3.fmu``), test 1's inputs and its offline run at 10 ms."""
    folder = tmp_path_factory.mktemp("built")
    r = _sh(
        "singletrack fmu build --fmi 2 --dt 0.01 -o car2.fmu && "
        "singletrack fmu build --fmi 3 --dt 0.01 -o car3.fmu && "
        "singletrack fmu inputs test1 --dt 0.01 -o test1_inputs.csv && "
        "singletrack run test1 --dt 0.01 --out results --quiet",
        folder,
        _env(folder),
    )
    assert r.returncode == 0, r.stderr
    return folder


def _take(built: Path, fmi: int, tmp_path: Path) -> None:
    """This test's own copy of the FMI ``fmi`` FMU as ``car.fmu`` (and the inputs) in ``tmp_path``."""
    shutil.copyfile(built / f"car{fmi}.fmu", tmp_path / "car.fmu")
    shutil.copyfile(built / "test1_inputs.csv", tmp_path / "test1_inputs.csv")


@pytest.mark.slow
@pytest.mark.parametrize("fmi", [2, 3])
def test_fmpy_simulate_exits_cleanly_with_scipy_installed(tmp_path, built, fmi):
    assert importlib.util.find_spec("scipy") is not None, "the point is a host environment with scipy"
    env = _env(tmp_path)
    _take(built, fmi, tmp_path)
    from fmpy.util import read_csv

    from singletrack import Result

    offline = Result.from_csv(built / "results" / "test1.csv")
    for k in range(3):
        r = _sh(
            "fmpy simulate car.fmu --input-file test1_inputs.csv --output-interval 0.01 "
            f"--stop-time 100 --output-file out{k}.csv",
            tmp_path,
            env,
        )
        assert r.returncode == 0, f"FMI {fmi} run {k}: exit status {r.returncode}: {r.stderr[-2000:]}"
        fmu = read_csv(str(tmp_path / f"out{k}.csv"))
        for col in ("vx_mps", "x_m", "y_m", "heading_deg", "distance_m"):
            assert np.array_equal(fmu[col], offline[col]), (k, col)


_PROBE = """
import atexit, ctypes, gc, glob, struct, sys
from fmpy import read_model_description, extract
from fmpy.fmi{fmi} import FMU{fmi}Slave


def symbols(path):
    # name -> value from the ELF .symtab (64-bit little-endian): the state is a local symbol
    data = open(path, "rb").read()
    shoff, = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", data, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize) for i in range(shnum)]
    out = {{}}
    for _, kind, _, _, offset, size, link, _, _, entsize in sections:
        if kind == 2:  # SHT_SYMTAB
            strings = sections[link][4]
            for k in range(size // entsize):
                name, _, _, _, value, _ = struct.unpack_from("<IBBHQQ", data, offset + k * entsize)
                out[data[strings + name:data.index(b"\\0", strings + name)].decode()] = value
    return out


def state():
    # the C layer's namespace-scope shared_ptr<PyState>: (object, control block, use count)
    obj = ctypes.c_void_p.from_address(STATE).value or 0
    ctrl = ctypes.c_void_p.from_address(STATE + 8).value or 0
    return obj, ctrl, ctypes.c_int32.from_address(ctrl + 8).value if ctrl else 0


atexit.register(lambda: print("state_after_python_exit %d %d %d" % state(), flush=True))  # runs last
md = read_model_description("car.fmu")
unzipped = str(extract("car.fmu"))
fmu = FMU{fmi}Slave(guid=md.guid, unzipDirectory=unzipped,
                    modelIdentifier=md.coSimulation.modelIdentifier)
fmu.instantiate()
{setup}
fmu.enterInitializationMode()
fmu.exitInitializationMode()
for k in range(10):
    fmu.doStep(k * 0.01, 0.01)
slave = next(m for n, m in sys.modules.items() if n.startswith("singletrack_fmi{fmi}_slave"))
globs = slave.__dict__
gc.collect()
print("refs", sys.getrefcount(globs) - 1, len(gc.get_referrers(globs)))
print("scipy_libs", int(any("scipy.libs" in line for line in open("/proc/self/maps"))))
binary = glob.glob(unzipped + "/binaries/*linux*/*.so")[0]
syms = symbols(binary)
lib = ctypes.CDLL(binary)  # already loaded: the same library
base = ctypes.cast(lib.finalizePythonInterpreter, ctypes.c_void_p).value - syms["finalizePythonInterpreter"]
STATE = base + syms["_ZN12_GLOBAL__N_17pyStateE"]
fmu.terminate()
fmu.freeInstance()
print("state_after_free %d %d %d" % state())
"""


@pytest.mark.slow
@pytest.mark.parametrize("fmi", [2, 3])
def test_fmu_leaves_the_host_heap_and_libraries_as_they_were(tmp_path, built, fmi):
    """The three causes of the abort at exit (docs/fmu.md), checked directly in a host that
    imported the FMU: (1) the slave module's globals hold exactly as many references as
    objects refer to them, counted against the interpreter's own referrer list (pythonfmu 0.7
    releases one it never took; the FMI 2 slave takes it back); (2) scipy's bundled native
    libraries (its libgfortran) are not mapped into the host (Linux: ``/proc/self/maps``);
    (3) the C layer's ``shared_ptr`` to its interpreter state, read from the binary's symbol
    table: after the host freed the instance it is the state's only owner (use count 1), so at
    exit the C++ static destructor would free the state and the library's destructor function
    then release it again in freed memory; once Python's exit handlers have run, before either
    of those, it must be empty."""
    env = _env(tmp_path)
    _take(built, fmi, tmp_path)
    setup = "fmu.setupExperiment(startTime=0.0)" if fmi == 2 else ""
    code = _PROBE.format(fmi=fmi, setup=setup)
    p = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    lines = dict(line.split(" ", 1) for line in p.stdout.splitlines() if " " in line)
    refcount, referrers = (int(x) for x in lines["refs"].split())
    assert refcount == referrers, f"slave globals: {refcount} references held, {referrers} referrers"
    assert lines["scipy_libs"] == "0", "scipy's native libraries were loaded into the host"
    obj, ctrl, use_count = (int(x) for x in lines["state_after_free"].split())
    assert obj != 0 and ctrl != 0 and use_count == 1, f"C layer state after freeInstance: {lines['state_after_free']}"
    assert lines["state_after_python_exit"] == "0 0 0", (
        f"the C layer still holds its interpreter state when the C++ exit code runs: "
        f"{lines['state_after_python_exit']} (object, control block, use count)"
    )
