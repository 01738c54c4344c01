"""Issue 24, items 8 and 10: a log replay never passes what it did not check (a tampered
log is one line naming the file and the fault; a replay of 0 rows is a failure), and the
run / gym / batch / Simulator doors that ended in tracebacks give one line instead."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from extras_helpers import need
from realtime_helpers import client_socket, server_thread
from singletrack.cli import main
from singletrack.errors import SingletrackError
from singletrack.realtime import protocol as pr
from singletrack.realtime.log import LogError, read_log
from singletrack.realtime.replay import replay
from singletrack.signals import INPUT_NAMES, N_INPUTS, U

ROOT = Path(__file__).resolve().parents[1]


def _one_line(capsys, *needles) -> str:
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1, err
    assert "Traceback" not in captured.err
    for n in needles:
        assert n in err[0], err[0]
    return err[0]


def _drive(srv, rows_per_segment=(12, 8)) -> None:
    """A lockstep session: init, some rows, a second init (a second x0), more rows."""
    s = client_socket(timeout=10.0)
    u = [0.0] * len(INPUT_NAMES)
    u[U.CONTACT_KEY] = 1.0
    u[U.THROTTLE_PEDAL] = 0.3
    seq = 1
    for k, n in enumerate(rows_per_segment):
        s.sendto(pr.encode_init(seq, u, {"vx_mps": 2.0 + k}), srv.address)
        s.recv(4096)
        for _ in range(n):
            seq += 1
            s.sendto(pr.encode_input(seq, u, pr.FLAG_SEQUENCED), srv.address)
            s.recv(4096)
        seq += 1
    s.close()


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """A real CSV log and a real Parquet log (one part per tick), each of 20 rows in two segments."""
    folder = tmp_path_factory.mktemp("logs")
    csv = folder / "good.csv"
    with server_thread(log=str(csv)) as srv:
        _drive(srv)
    out = {"csv": csv}
    need("pyarrow", "dask")
    parquet = folder / "good.parquet"
    with server_thread(log=str(parquet), log_flush_s=0.0) as srv:
        _drive(srv)
    out["parquet"] = parquet
    return out


def _refused(path, tmp_path, capsys, *needles) -> str:
    """replay on the command line: exit 2, one line naming the file and the fault."""
    assert main(["replay", str(path), "--out", str(tmp_path / "out")]) == 2
    line = _one_line(capsys, str(path), *needles)
    assert not (tmp_path / "out").exists()  # nothing written for a log that was not replayed
    return line


def test_the_untampered_logs_replay_identically(logs):
    for path in logs.values():
        rep = replay(path)
        assert rep.identical and rep.rows == 20 and read_log(path).n_rows == 20
        # one segment per init (the CSV also keeps the server's start state, with no rows)
        assert [n for n in (seg.data.shape[0] for seg in read_log(path).segments) if n] == [12, 8]


# ------------------------------------------------------------------------------------ CSV logs


def _tamper_csv(logs, tmp_path, edit) -> Path:
    lines = logs["csv"].read_text().split("\n")
    out = tmp_path / "bad.csv"
    out.write_text("\n".join(edit(lines)))
    return out


def _edit_meta(change):
    def edit(lines):
        i = next(i for i, line in enumerate(lines) if line.startswith("# meta "))
        lines[i] = "# meta " + change(json.loads(lines[i][7:]))
        return lines

    return edit


def _without(key):
    return _edit_meta(lambda m: json.dumps({k: v for k, v in m.items() if k != key}))


@pytest.mark.parametrize(
    "edit,needles",
    [
        (_without("vehicle"), ["meta", "'vehicle'"]),
        (_without("dt_s"), ["meta", "'dt_s'"]),
        (_without("variant"), ["meta", "'variant'"]),
        (_edit_meta(lambda m: json.dumps(dict(m, dt_s=None))), ["dt_s = None", "number"]),
        (_edit_meta(lambda m: json.dumps(dict(m, dt_s=-0.001))), ["dt_s = -0.001"]),
        (_edit_meta(lambda m: json.dumps(dict(m, variant="fast"))), ["variant = 'fast'", "default"]),
        (_edit_meta(lambda m: json.dumps(dict(m, vehicle=7))), ["vehicle = 7"]),
        (_edit_meta(lambda m: json.dumps(list(m.items()))), ["JSON list", "object"]),
        (_edit_meta(lambda m: "{not json"), ["not valid JSON"]),
        (lambda lines: [line for line in lines if not line.startswith("# x0 ")], ["before any '# x0' line"]),
        (lambda lines: [line for line in lines if not line.startswith("# meta ")], ["no '# meta' line"]),
        (lambda lines: lines[:5] + [lines[5].replace(",", ",x", 1)] + lines[6:], [":6: field 2 = 'x2'", "number"]),
    ],
    ids=[
        "no-vehicle",
        "no-dt_s",
        "no-variant",
        "dt_s-null",
        "dt_s-negative",
        "variant-unknown",
        "vehicle-number",
        "meta-json-list",
        "meta-not-json",
        "x0-lines-removed",
        "meta-line-removed",
        "field-not-a-number",
    ],
)
def test_a_tampered_csv_log_is_one_line_naming_the_file(logs, tmp_path, capsys, edit, needles):
    path = _tamper_csv(logs, tmp_path, edit)
    _refused(path, tmp_path, capsys, *needles)
    with pytest.raises(SingletrackError) as err:
        replay(path)
    assert "\n" not in str(err.value) and str(path) in str(err.value)


def test_rows_without_their_x0_are_never_dropped_silently(logs, tmp_path):
    path = _tamper_csv(logs, tmp_path, lambda lines: [line for line in lines if not line.startswith("# x0 ")])
    with pytest.raises(LogError, match="x0"):
        read_log(path)


def test_a_log_of_no_rows_is_not_a_passed_replay(logs, tmp_path, capsys):
    lines = logs["csv"].read_text().split("\n")
    header = next(i for i, line in enumerate(lines) if line.startswith("wall_s,"))
    path = tmp_path / "empty.csv"
    path.write_text("\n".join(lines[: header + 1]) + "\n")
    assert read_log(path).n_rows == 0  # a readable log ...
    line = _refused(path, tmp_path, capsys, "no rows")  # ... but nothing was compared: a failure
    assert "identical" not in line


def test_the_command_line_prints_no_traceback(logs, tmp_path):
    path = _tamper_csv(logs, tmp_path, _edit_meta(lambda m: json.dumps(dict(m, dt_s=None))))
    r = subprocess.run(
        [sys.executable, "-m", "singletrack.cli", "replay", str(path), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )
    assert r.returncode == 2, r.stdout + r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1 and str(path) in r.stderr


# -------------------------------------------------------------------------------- Parquet logs


def _parquet_copy(logs, tmp_path) -> Path:
    out = tmp_path / "bad.parquet"
    shutil.copytree(logs["parquet"], out)
    return out


def _rewrite_part(part: Path, change) -> None:
    import pyarrow.parquet as pq

    table = pq.read_table(part)
    pq.write_table(change(table), part)


def _drop_metadata(key):
    def change(table):
        md = dict(table.schema.metadata)
        del md[key.encode()]
        return table.replace_schema_metadata(md)

    return change


def test_parquet_log_has_several_parts(logs, tmp_path):
    folder = _parquet_copy(logs, tmp_path)
    assert len(sorted(folder.glob("part-*.parquet"))) > 5


@pytest.mark.parametrize(
    "which,change,needles",
    [
        (0, _drop_metadata("singletrack_meta"), ["part-000001.parquet", "singletrack_meta"]),
        (3, _drop_metadata("singletrack_meta"), ["part-000004.parquet", "singletrack_meta"]),
        (0, _drop_metadata("singletrack_x0_events"), ["part-000001.parquet", "singletrack_x0_events"]),
        (5, _drop_metadata("singletrack_x0_events"), ["part-000006.parquet", "singletrack_x0_events"]),
        (4, lambda t: t.drop_columns(["vx_mps"]), ["part-000005.parquet", "no column 'vx_mps'"]),
        (4, lambda t: t.drop_columns(["seq"]), ["part-000005.parquet", "no column 'seq'"]),
    ],
    ids=["no-meta-first", "no-meta-later", "no-x0-first", "no-x0-later", "column-dropped", "seq-dropped"],
)
def test_a_tampered_parquet_part_is_one_line_naming_it(logs, tmp_path, capsys, which, change, needles):
    folder = _parquet_copy(logs, tmp_path)
    part = sorted(folder.glob("part-*.parquet"))[which]
    _rewrite_part(part, change)
    _refused(folder, tmp_path, capsys, *needles)


def _set_metadata(key, value):
    def change(table):
        md = dict(table.schema.metadata)
        md[key.encode()] = value.encode()
        return table.replace_schema_metadata(md)

    return change


@pytest.mark.parametrize(
    "change,needles",
    [
        (_set_metadata("singletrack_meta", json.dumps([1, 2])), ["JSON list"]),
        (_set_metadata("singletrack_meta", json.dumps({"dt_s": None})), ["meta has no 'variant'"]),
        (_set_metadata("singletrack_x0_events", "[[0, [1, 2]]]"), ["singletrack_x0_events[0]"]),
        (_set_metadata("singletrack_x0_events", "{}"), ["singletrack_x0_events", "JSON object"]),
        (_set_metadata("singletrack_x0_events", "[[99, []]]"), ["singletrack_x0_events[0]"]),
        (_set_metadata("singletrack_x0_events", "[]"), ["no x0 event at row 0"]),
    ],
    ids=["meta-list", "meta-dt-null", "x0-short", "x0-object", "x0-row-outside", "x0-none"],
)
def test_bad_parquet_metadata_is_one_line(logs, tmp_path, capsys, change, needles):
    folder = _parquet_copy(logs, tmp_path)
    for part in sorted(folder.glob("part-*.parquet")):
        _rewrite_part(part, change)
    _refused(folder, tmp_path, capsys, *needles)


def test_a_missing_parquet_part_is_named(logs, tmp_path, capsys):
    folder = _parquet_copy(logs, tmp_path)
    parts = sorted(folder.glob("part-*.parquet"))
    parts[4].unlink()
    _refused(folder, tmp_path, capsys, parts[5].name, "missing")


def test_a_part_that_is_not_parquet_is_one_line(logs, tmp_path, capsys):
    folder = _parquet_copy(logs, tmp_path)
    part = sorted(folder.glob("part-*.parquet"))[2]
    part.write_bytes(b"PAR1 not really")
    _refused(folder, tmp_path, capsys, part.name, "not a readable Parquet file")


# ------------------------------------------------------------------------------ run --duration


@pytest.mark.parametrize("duration", ["1e308", "inf", "nan", "-1", "1e7", "-0.5"])
def test_run_duration_outside_the_scenario_range_is_one_line(tmp_path, capsys, duration):
    with pytest.raises(SystemExit) as exit_:
        main(["run", "test1", "--duration", duration, "--out", str(tmp_path), "--quiet"])
    assert exit_.value.code == 2
    _one_line(capsys, "--duration", repr(duration), "0 ... 1e+06 s")
    assert not any(tmp_path.iterdir())


def test_run_duration_at_the_maximum_is_refused_by_its_memory_need(tmp_path, capsys):
    assert main(["run", "test1", "--duration", "1e6", "--out", str(tmp_path), "--quiet"]) == 2
    _one_line(capsys, "1000000000 steps", "GiB")


def test_run_duration_zero_is_the_start_row(tmp_path, capsys):
    assert main(["run", "test1", "--duration", "0", "--out", str(tmp_path), "--quiet"]) == 0
    assert "(1 rows)" in capsys.readouterr().out


# ---------------------------------------------------------------------------------- gym seeds


@pytest.fixture(scope="module")
def vector_env():
    gymnasium = need("gymnasium", "gym")
    import singletrack.gym  # noqa: F401  (registers the environments)

    envs = gymnasium.make_vec(
        "singletrack/PathFollow-v0", num_envs=3, vectorization_mode="vector_entry_point", randomisation=True
    )
    yield envs
    envs.close()


def _episode(envs, seed, steps=5):
    obs, _ = envs.reset(seed=seed)
    rows = [obs.copy(), envs.core.X.copy()]
    act = np.zeros((envs.num_envs, envs.single_action_space.shape[0]), np.float32)
    act[:, 1] = 0.4
    for _ in range(steps):
        rows.append(envs.step(act)[0].copy())
    return rows


def _bits_equal(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert x.dtype == y.dtype and np.array_equal(x.view(np.uint8), y.view(np.uint8))


@pytest.mark.parametrize("seed", [np.int64(5), np.int32(5), np.uint64(5)])
def test_a_numpy_integer_seed_is_that_integer_bit_for_bit(vector_env, seed):
    _bits_equal(_episode(vector_env, seed), _episode(vector_env, 5))
    _bits_equal(_episode(vector_env, [np.int64(5), 6, np.uint8(7)]), _episode(vector_env, 5))
    assert not np.array_equal(_episode(vector_env, 6)[0], _episode(vector_env, 5)[0])  # the seed matters


@pytest.mark.parametrize(
    "seed,needle",
    [
        (1.5, "seed = 1.5 (float)"),
        (np.float64(5.0), "(float64)"),
        (True, "seed = True (bool)"),
        (-1, "seed = -1"),
        ("5", "seed = '5' (str)"),
        ([1, 2.5, 3], "seed[1] = 2.5"),
        ([1, None, True], "seed[2] = True"),
    ],
)
def test_a_seed_that_is_not_a_whole_number_is_one_line(vector_env, seed, needle):
    from singletrack.gym import GymError

    with pytest.raises(GymError) as err:
        vector_env.reset(seed=seed)
    msg = str(err.value)
    assert needle in msg and "whole number >= 0" in msg and "\n" not in msg


def test_the_single_env_takes_numpy_seeds_and_refuses_floats():
    gymnasium = need("gymnasium", "gym")
    import singletrack.gym  # noqa: F401
    from singletrack.gym import GymError

    env = gymnasium.make("singletrack/PathFollow-v0", randomisation=True)
    a, _ = env.reset(seed=np.int64(11))
    b, _ = env.reset(seed=11)
    assert np.array_equal(a.view(np.uint8), b.view(np.uint8))
    with pytest.raises(GymError, match=r"seed = 1\.5 \(float\): must be a whole number >= 0"):
        env.reset(seed=1.5)
    env.close()


# ------------------------------------------------------------------------- simulate_many arguments


@pytest.mark.parametrize("name", ["chunk_size", "workers"])
@pytest.mark.parametrize("value", [0, -1, 1.5, True, "2"])
def test_simulate_many_chunk_size_and_workers_must_be_whole_numbers_from_one(name, value):
    from singletrack import simulate_many
    from singletrack.scenario import scenario_from_dict

    jobs = [scenario_from_dict({"name": "a", "duration_s": 0.01})] * 2
    with pytest.raises(SingletrackError) as err:
        simulate_many(jobs, **{name: value})
    assert str(err.value).startswith(f"{name} = {value!r}: must be a whole number >= 1")


def test_simulate_many_takes_a_numpy_chunk_size():
    from concurrent.futures import ThreadPoolExecutor

    from singletrack import simulate_many
    from singletrack.scenario import scenario_from_dict

    jobs = [scenario_from_dict({"name": f"j{i}", "duration_s": 0.01}) for i in range(3)]
    with ThreadPoolExecutor(1) as ex:
        got = simulate_many(jobs, ex, chunk_size=np.int64(2), traces=False)
    assert len(got) == 3 and all(r is not None for r in got)


# -------------------------------------------------------------------------- Simulator arguments


@pytest.fixture(scope="module")
def sim():
    from singletrack import Simulator

    return Simulator()


@pytest.mark.parametrize("given,kind", [(None, "NoneType"), ([0.3], "list"), (0.5, "float")])
def test_simulator_step_needs_a_mapping(sim, given, kind):
    from singletrack.errors import InputError

    before = sim.x.copy()
    with pytest.raises(InputError) as err:
        sim.step(given)
    msg = str(err.value)
    assert msg.startswith(f"inputs: a {kind} was given; must be a mapping of input names to numbers")
    assert "\n" not in msg
    assert np.array_equal(sim.x, before)


@pytest.mark.parametrize(
    "inputs,needle",
    [
        (np.zeros(3), f"inputs: shape (3,) was given; must be the {N_INPUTS} inputs"),
        (np.zeros((2, N_INPUTS)), f"inputs: shape (2, {N_INPUTS}) was given"),
        ("abc", "inputs: a str that is not numbers"),
        (np.full(N_INPUTS, np.nan), "input contact_key = nan"),
    ],
)
def test_set_initial_refuses_inputs_that_are_not_the_n_inputs(sim, inputs, needle):
    from singletrack.errors import InputError

    before = sim.start_state
    with pytest.raises(InputError) as err:
        sim.set_initial({}, inputs)
    assert needle in str(err.value) and "\n" not in str(err.value)
    assert np.array_equal(sim.start_state, before)
    assert np.array_equal(sim.set_initial({}, sim.inputs), sim.state_for({}))  # the right form still works
