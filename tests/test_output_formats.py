"""Output size options of ``run`` and ``cue``: ``--format csv|parquet``, ``--every N`` and
``--precision full|signal``; the readers (``Result.from_csv``, ``plot``'s ``load_run``,
``cue``) read what they write, and full precision stays bit for bit."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from extras_helpers import need
from singletrack.cli import main
from singletrack.motion.cue import CUE_COLUMNS, CUE_DECIMALS_BY_NAME
from singletrack.plots import load_run
from singletrack.results import Result, signal_decimals
from singletrack.signals import OUTPUT_NAMES

RUN = ["run", "stop_and_go", "--duration", "3", "--quiet"]


@pytest.fixture(scope="module")
def full(tmp_path_factory):
    out = tmp_path_factory.mktemp("full")
    assert main([*RUN, "--out", str(out)]) == 0
    return Result.from_csv(out / "stop_and_go.csv"), out


def test_signal_decimals_per_unit():
    got = dict(zip(OUTPUT_NAMES, signal_decimals(OUTPUT_NAMES), strict=True))
    expected = {
        "time_s": 6,
        "steer_deg": 4,
        "vx_mps": 4,
        "ax_mps2": 4,
        "yaw_rate_dps": 4,
        "yaw_acc_dps2": 3,
        "engine_speed_rpm": 2,
        "engine_torque_nm": 3,
        "fz_front_n": 1,
        "x_m": 4,
        "slip_ratio_front": 5,
        "gear": None,
        "clutch_state": None,
        "abs_active": None,
        "engine_running": None,
    }
    assert {k: got[k] for k in expected} == expected
    cue = dict(zip(CUE_COLUMNS, signal_decimals(CUE_COLUMNS, CUE_DECIMALS_BY_NAME), strict=True))
    assert (cue["leg3_m"], cue["surge_m"], cue["roll_deg"], cue["platform_fx_mps2"], cue["limiter_scale"]) == (
        6,
        6,
        4,
        4,
        6,
    )


def test_run_signal_precision_is_smaller_and_read_back_within_its_resolution(full, tmp_path):
    ref, ref_dir = full
    assert main([*RUN, "--out", str(tmp_path), "--precision", "signal"]) == 0
    path = tmp_path / "stop_and_go.csv"
    assert path.stat().st_size < 0.6 * (ref_dir / "stop_and_go.csv").stat().st_size
    back = Result.from_csv(path)
    assert np.array_equal(load_run(path).data, back.data)
    for j, d in enumerate(signal_decimals(OUTPUT_NAMES)):
        err = np.abs(back.data[:, j] - ref.data[:, j]).max()
        if d is None:
            assert err == 0.0, OUTPUT_NAMES[j]
        else:
            assert err <= 0.5 * 10.0**-d * (1 + 1e-9), OUTPUT_NAMES[j]
    assert np.abs(back["vx_mps"] - ref["vx_mps"]).max() > 0  # really rounded


def test_run_every_keeps_rows_0_n_2n_bit_for_bit(full, tmp_path, capsys):
    ref, _ = full
    assert main([*RUN, "--out", str(tmp_path), "--every", "7"]) == 0
    assert "(429 rows, one every 7 steps)" in capsys.readouterr().out
    back = Result.from_csv(tmp_path / "stop_and_go.csv")
    assert np.array_equal(back.data, ref.data[::7])


def test_run_parquet_round_trips_bit_for_bit_with_its_meta(full, tmp_path):
    need("pyarrow", "dask")
    ref, _ = full
    assert main([*RUN, "--out", str(tmp_path), "--format", "parquet", "--every", "4"]) == 0
    back = Result.from_parquet(tmp_path / "stop_and_go.parquet")
    assert np.array_equal(back.data, ref.data[::4])
    assert back.meta["every"] == 4 and back.meta["dt_s"] == 0.001 and back.meta["precision"] == "full"
    assert not (tmp_path / "stop_and_go.csv").exists()


def test_parquet_without_pyarrow_is_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)
    run = tmp_path / "r.csv"
    for cmd in ([*RUN], ["cue", str(run), "--no-plot"]):
        assert main([*cmd, "--out", str(tmp_path / "out"), "--format", "parquet"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--format parquet needs pyarrow" in err[0], err
        assert not (tmp_path / "out").exists()
        run.write_text("not even read\n")


@pytest.mark.parametrize(
    "args, message",
    [
        (["--every", "0"], "--every: '0' must be >= 1"),
        (["--every", "1.5"], "--every: '1.5' is not a whole number"),
        (["--format", "xls"], "--format: invalid choice: 'xls'"),
        (["--precision", "half"], "--precision: invalid choice: 'half'"),
    ],
)
def test_bad_output_options_are_one_line(tmp_path, capsys, args, message):
    for cmd in (["run", "stop_and_go"], ["cue", str(tmp_path / "r.csv")]):
        with pytest.raises(SystemExit) as exc:
            main([*cmd, *args, "--out", str(tmp_path)])
        assert exc.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], err


def read_cue(path) -> np.ndarray:
    assert path.read_text().split("\n", 1)[0] == ",".join(CUE_COLUMNS)
    return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def test_cue_every_precision_and_parquet(full, tmp_path):
    ref, ref_dir = full
    run = ref_dir / "stop_and_go.csv"
    assert main(["cue", str(run), "--out", str(tmp_path / "a"), "--no-plot"]) == 0
    a = read_cue(tmp_path / "a" / "stop_and_go_cue.csv")
    assert main(["cue", str(run), "--out", str(tmp_path / "b"), "--no-plot", "--every", "10"]) == 0
    b = read_cue(tmp_path / "b" / "stop_and_go_cue.csv")
    assert np.array_equal(b.view(np.uint64), a[::10].view(np.uint64))  # the cue ran at every row
    sa = json.loads((tmp_path / "a" / "stop_and_go_cue.json").read_text())
    sb = json.loads((tmp_path / "b" / "stop_and_go_cue.json").read_text())
    assert (sb["every"], sb["rows"], sb["rows_written"]) == (10, len(ref), b.shape[0])
    assert sb["perception"] == sa["perception"] and sa["every"] == 1
    assert main(["cue", str(run), "--out", str(tmp_path / "c"), "--no-plot", "--precision", "signal"]) == 0
    path_c = tmp_path / "c" / "stop_and_go_cue.csv"
    c = read_cue(path_c)
    assert path_c.stat().st_size < 0.6 * (tmp_path / "a" / "stop_and_go_cue.csv").stat().st_size
    for j, d in enumerate(signal_decimals(CUE_COLUMNS, CUE_DECIMALS_BY_NAME)):
        assert np.abs(c[:, j] - a[:, j]).max() <= 0.5 * 10.0**-d * (1 + 1e-9), CUE_COLUMNS[j]


def test_cue_of_a_parquet_run_equals_the_cue_of_its_csv(full, tmp_path):
    need("pyarrow", "dask")
    from singletrack.results import read_parquet_table

    _, ref_dir = full
    for every in ("1", "5"):
        out = tmp_path / every
        assert main([*RUN, "--out", str(out), "--every", every]) == 0
        assert main([*RUN, "--out", str(out), "--every", every, "--format", "parquet"]) == 0
        assert main(["cue", str(out / "stop_and_go.csv"), "--out", str(out / "csv"), "--no-plot"]) == 0
        assert main(["cue", str(out / "stop_and_go.parquet"), "--out", str(out / "pq"), "--no-plot"]) == 0
        a = read_cue(out / "csv" / "stop_and_go_cue.csv")
        b = read_cue(out / "pq" / "stop_and_go_cue.csv")
        assert np.array_equal(a.view(np.uint64), b.view(np.uint64)), every
        assert json.loads((out / "pq" / "stop_and_go_cue.json").read_text())["dt_s"] == pytest.approx(
            0.001 * int(every)
        )
    run = str(ref_dir / "stop_and_go.csv")
    assert main(["cue", run, "--out", str(tmp_path / "q"), "--no-plot", "--format", "parquet"]) == 0
    assert main(["cue", run, "--out", str(tmp_path / "r"), "--no-plot"]) == 0
    cols, data, meta = read_parquet_table(tmp_path / "q" / "stop_and_go_cue.parquet")
    assert tuple(cols) == CUE_COLUMNS and meta["every"] == 1 and meta["dt_s"] == 0.001
    assert np.array_equal(data.view(np.uint64), read_cue(tmp_path / "r" / "stop_and_go_cue.csv").view(np.uint64))


def test_run_replaces_a_symlink_at_its_output(tmp_path):
    precious = tmp_path / "precious.txt"
    precious.write_text("keep me\n")
    out = tmp_path / "out"
    out.mkdir()
    (out / "stop_and_go.csv").symlink_to(precious)
    assert main(["run", "stop_and_go", "--duration", "0.1", "--quiet", "--out", str(out)]) == 0
    assert precious.read_text() == "keep me\n" and not (out / "stop_and_go.csv").is_symlink()
