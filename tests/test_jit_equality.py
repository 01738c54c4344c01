"""Compiled and plain Python are one source: same outputs on the report drives.

The plain-Python side runs in a subprocess with SINGLETRACK_JIT=0 (the switch
is read at import). To keep it fast the drives run at dt = 0.01 s (the
report's own step) over their full duration, and test1 also at dt = 1 ms
over its first 25 s (drive-off, shifts, roll-out start).

The numba cache on a read-only package and home: the cold start's test
(tests/test_compile_notice.py).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import singletrack
from singletrack.scenario import load_scenario

SRC = Path(singletrack.__file__).resolve().parent
REL_TOL = 1e-12
#: (scenario, dt, duration or None for the full drive)
DRIVES = [
    ("test1", 0.01, None),
    ("test2", 0.01, None),
    ("test3", 0.01, None),
    ("stop_and_go", 0.01, None),
    ("reverse", 0.01, None),
    ("parking", 0.01, None),
    ("test1", 0.001, 25.0),
]

_CHILD = r"""
import sys, dataclasses, numpy as np, singletrack
from singletrack._jit import JIT_ENABLED
from singletrack.scenario import load_scenario
assert not JIT_ENABLED, "SINGLETRACK_JIT=0 was not honoured"
out = {}
for i, (name, dt, dur) in enumerate(eval(sys.argv[2])):
    sc = load_scenario(name)
    if dur is not None:
        sc = dataclasses.replace(sc, duration_s=dur)
    out[f"d{i}"] = singletrack.simulate(sc, dt=dt).data
np.savez(sys.argv[1], **out)
"""


def _run(name, dt, dur):
    import dataclasses

    sc = load_scenario(name)
    if dur is not None:
        sc = dataclasses.replace(sc, duration_s=dur)
    return singletrack.simulate(sc, dt=dt).data


def _rel_diff(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| / max(|a|, |b|) over the entries where either is nonzero."""
    scale = np.maximum(np.abs(a), np.abs(b))
    nz = scale > 0
    return float(np.max(np.abs(a - b)[nz] / scale[nz])) if nz.any() else 0.0


@pytest.fixture(scope="module")
def plain_python(tmp_path_factory):
    path = tmp_path_factory.mktemp("plain") / "plain.npz"
    env = dict(os.environ, SINGLETRACK_JIT="0")
    subprocess.run([sys.executable, "-c", _CHILD, str(path), repr(DRIVES)], env=env, check=True, timeout=300)
    with np.load(path) as f:
        return {k: f[k] for k in f.files}


@pytest.mark.parametrize("i", range(len(DRIVES)), ids=[f"{n}-dt{dt}" for n, dt, _ in DRIVES])
def test_compiled_equals_plain_python(plain_python, i):
    name, dt, dur = DRIVES[i]
    compiled = _run(name, dt, dur)
    plain = plain_python[f"d{i}"]
    assert compiled.shape == plain.shape
    assert np.isfinite(compiled).all()
    # the same values where one is zero and the other is not would be a relative difference of 1
    worst = _rel_diff(compiled, plain)
    assert worst <= REL_TOL, f"{name} at dt={dt}: relative difference {worst:.3e} > {REL_TOL:g}"


def test_jit_switch_really_switches(plain_python):
    """The comparison above would be empty if both sides were compiled: the
    compiled side must be numba dispatchers, the child checked it was not."""
    from singletrack import vehicle

    assert hasattr(vehicle.evaluate_wheels, "py_func")
