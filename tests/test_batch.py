"""Many runs: compiled batches, executors, Dask, sweep files and ``singletrack sweep``.

Checks against things the batch code does not compute itself: ``simulate()``
run alone (bit-identical traces), summaries recomputed with numpy from the
trace, the stopping distance v0^2 / (2 mu g) of a locked-wheel stop, the
grid's cartesian product, and the same numbers from every executor.
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import singletrack
from singletrack.batch import (
    SUMMARY_NAMES,
    Job,
    as_job,
    load_sweep,
    read_table,
    run_jobs_here,
    simulate_many,
    sweep_from_dict,
    write_table,
)
from singletrack.cli import main
from singletrack.errors import ScenarioError, SingletrackError
from singletrack.scenario import builtin_scenario_names, load_scenario, scenario_from_dict

SWEEPS = Path(__file__).resolve().parents[1] / "benchmarks" / "sweeps"
G = 9.81


def brake_scenario(v0=20.0, duration=8.0):
    """Neutral, rolling at v0, full brake pedal as a step at t = 1 s."""
    return scenario_from_dict(
        {
            "name": "brake",
            "duration_s": duration,
            "initial": {"vx_mps": v0},
            "inputs": {"brake_pedal": [[0, 0], [1.0, 0], [1.0, 1]]},
        }
    )


def path_scenario():
    pts = [[0.0, 0.0]] + [[10.0 + 20.0 * np.sin(a), 20.0 - 20.0 * np.cos(a)] for a in np.linspace(0, 2.5, 12)]
    return scenario_from_dict(
        {
            "name": "path",
            "duration_s": 12.0,
            "path": pts,
            "inputs": {
                "manual_gear_stick": [[0, 0], [0.5, 1]],
                "clutch_pedal": [[0, 1], [0.8, 1], [2.0, 0]],
                "target_speed_mps": 8.0,
            },
        }
    )


NO_RESISTANCE = {
    "aero.drag_coefficient": 0.0,
    "aero.lift_coefficient": 0.0,
    "rolling_resistance.f0": 0.0,
    "rolling_resistance.k_s2pm2": 0.0,
}


# ---- the compiled batch is simulate(), job by job ------------------------------------------------


def test_batch_traces_are_bit_identical_to_simulate_on_every_builtin_scenario():
    names = builtin_scenario_names()
    jobs = [Job(n, dt=0.01) for n in names] + [Job(path_scenario(), dt=0.01), Job("stop_and_go", dt=0.002)]
    res = simulate_many(jobs, executor="local")
    assert len(res) == len(jobs)
    for job, r in zip(jobs, res, strict=True):
        ref = singletrack.simulate(job.scenario, dt=job.dt)
        assert r.job is job
        assert r.result.data.shape == ref.data.shape
        assert np.array_equal(r.result.data, ref.data), f"{job.scenario}: batch differs from simulate()"


def test_overrides_and_variant_reach_the_run_and_batching_does_not_change_a_job():
    sc = brake_scenario()
    jobs = [
        Job(sc, overrides={"body.mass_kg": m, "environment.road_friction": mu}, variant=var, dt=0.005)
        for m in (1200.0, 1900.0)
        for mu in (0.4, 0.9)
        for var in ("default", "thesis")
    ]
    together = run_jobs_here(jobs, traces=True)
    for job, r in zip(jobs, together, strict=True):
        alone = run_jobs_here([job], traces=True, parallel=False)[0]
        assert np.array_equal(alone.result.data, r.result.data)
        veh = singletrack.load_vehicle().with_values(job.overrides)
        ref = singletrack.simulate(sc, vehicle=veh, variant=job.variant, dt=job.dt)
        assert np.array_equal(ref.data, r.result.data)
    # the overrides matter: the summaries of the 8 jobs are all different
    assert len({r.summary["stopping_distance_m"] for r in together}) == len(jobs)


def test_jobs_of_different_steps_and_durations_are_grouped_and_keep_their_order():
    jobs = [("test2",), Job("reverse", dt=0.01), {"scenario": "parking", "dt": 0.005}, Job("reverse", dt=0.02)]
    res = simulate_many([j if not isinstance(j, tuple) else Job(*j, dt=0.01) for j in jobs], executor="local")
    assert [len(r.result) for r in res] == [10001, 2001, 8001, 1001]
    assert res[0].result.name == "test2" and res[2].result.name == "parking"


def test_summary_matches_numpy_on_the_trace():
    sc = load_scenario("test3")
    r = simulate_many([Job(sc, dt=0.01)], executor="local")[0]
    d = r.result
    s = r.summary
    assert set(s) == set(SUMMARY_NAMES)
    assert s["peak_ay_mps2"] == np.max(np.abs(d["ay_mps2"]))
    assert s["min_ax_mps2"] == np.min(d["ax_mps2"]) and s["peak_ax_mps2"] == np.max(d["ax_mps2"])
    assert s["max_speed_mps"] == pytest.approx(np.max(np.hypot(d["vx_mps"], d["vy_mps"])), rel=1e-15)
    assert s["final_speed_mps"] == d["vx_mps"][-1]
    assert s["final_distance_m"] == d["distance_m"][-1]
    assert s["peak_yaw_rate_dps"] == np.max(np.abs(d["yaw_rate_dps"]))
    assert s["max_engine_speed_rpm"] == np.max(d["engine_speed_rpm"])
    moving = np.hypot(d["vx_mps"], d["vy_mps"]) > 0.5
    assert s["peak_beta_deg"] == np.max(np.abs(d["beta_deg"][moving]))
    # brake onset: the scenario's own pedal points (np.interp) first above 0 while moving;
    # stop = first exact zero after it
    t = d["time_s"]
    pts = np.asarray(sc.inputs["brake_pedal"])
    pedal = np.interp(t, pts[:, 0], pts[:, 1])
    k0 = np.flatnonzero((pedal > 0.0) & (np.abs(d["vx_mps"]) > 0.5))[0]
    assert np.flatnonzero((d["brake_force_n"] > 0) & (np.abs(d["vx_mps"]) > 0.5))[0] == k0
    k1 = k0 + np.flatnonzero(d["vx_mps"][k0:] == 0.0)[0]
    assert s["brake_start_s"] == pytest.approx(t[k0], abs=1e-9)
    assert s["stop_time_s"] == pytest.approx(t[k1], abs=1e-9)
    assert s["stopping_distance_m"] == pytest.approx(d["distance_m"][k1] - d["distance_m"][k0], rel=1e-12)
    assert 55.0 < s["stop_time_s"] < 75.0  # the report's drives brake to a stop after 60 s


@pytest.mark.parametrize("mu", [0.3, 0.6, 0.85])
def test_locked_wheel_stopping_distance_is_v0_squared_over_two_mu_g(mu):
    """The report's model (thesis): no drag or rolling resistance, neutral: both axles lock
    (brake coefficient 0.9 >= mu), locked axles slide at mu F_z (eq. 1-27) and do not turn,
    so the car decelerates at mu g whatever its mass and stops after v0^2 / (2 mu g);
    semi-implicit Euler is within v0 dt. (The wheel model's locked wheels slide at the
    PAC2002 force at kappa = -1: tests/test_physics_brakes.py.)"""
    v0, dt = 20.0, 0.001
    jobs = [
        Job(
            brake_scenario(v0),
            overrides={**NO_RESISTANCE, "environment.road_friction": mu, "body.mass_kg": m},
            variant="thesis",
            dt=dt,
        )
        for m in (1200.0, 1800.0)
    ]
    for r in simulate_many(jobs, executor="local", traces=False):
        s = r.summary
        assert r.result is None
        assert s["brake_start_s"] == pytest.approx(1.0) and s["brake_start_speed_mps"] == v0
        assert s["stopping_distance_m"] == pytest.approx(v0**2 / (2 * mu * G), abs=v0 * dt)
        assert s["stop_time_s"] - s["brake_start_s"] == pytest.approx(v0 / (mu * G), abs=2 * dt)
        assert s["min_ax_mps2"] == pytest.approx(-mu * G, rel=1e-9)
        assert s["final_speed_mps"] == 0.0


def test_no_stop_gives_nan():
    s = simulate_many([Job("test1", dt=0.01)], executor="local", traces=False)[0].summary
    assert not np.isnan(s["stop_time_s"])
    sc = scenario_from_dict({"name": "coast", "duration_s": 3.0, "initial": {"vx_mps": 10.0}})
    s = simulate_many([Job(sc, dt=0.01)], executor="local", traces=False)[0].summary
    assert np.isnan(s["brake_start_s"]) and np.isnan(s["stop_time_s"]) and np.isnan(s["stopping_distance_m"])


# ---- executors -------------------------------------------------------------------------------------


def _grid_jobs(n_mass=4, n_mu=3):
    sc = brake_scenario(duration=6.0)
    return [
        Job(sc, overrides={"body.mass_kg": 1200.0 + 150.0 * i, "environment.road_friction": 0.4 + 0.2 * k}, dt=0.01)
        for i in range(n_mass)
        for k in range(n_mu)
    ]


def _same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert x.job.overrides == y.job.overrides
        assert np.array_equal(
            np.asarray(list(x.summary.values())), np.asarray(list(y.summary.values())), equal_nan=True
        )
        if x.result is not None or y.result is not None:
            assert np.array_equal(x.result.data, y.result.data)


def test_process_pool_default_and_given_executors_agree_with_local():
    jobs = _grid_jobs()
    local = simulate_many(jobs, executor="local")
    done = []
    default_pool = simulate_many(jobs, workers=2, progress=lambda d, t: done.append((d, t)))
    _same(local, default_pool)
    assert done[-1] == (len(jobs), len(jobs)) and [d for d, _ in done] == sorted(d for d, _ in done)
    with ThreadPoolExecutor(2) as ex:  # many threads at once use the serial kernel
        _same(local, simulate_many(jobs, ex, chunk_size=1))
    with ProcessPoolExecutor(2) as ex:
        _same(local, simulate_many(jobs, ex, traces=True, chunk_size=5))


def test_dask_client_and_scheduler_address_give_the_same_results(tmp_path):
    from dask import distributed  # the [dask] extra; CI installs it

    jobs = _grid_jobs(3, 2)
    local = simulate_many(jobs, executor="local", traces=False)
    spec = tmp_path / "s.toml"
    spec.write_text('scenario = "reverse"\ndt_s = 0.02\n[grid]\n"environment.road_friction" = [0.5, 0.9]\n')
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        with distributed.Client(cluster) as client:
            _same(local, simulate_many(jobs, client, traces=False))
        assert (
            main(
                [
                    "sweep",
                    str(spec),
                    "--scheduler",
                    cluster.scheduler_address,
                    "--quiet",
                    "--out",
                    str(tmp_path / "remote.csv"),
                ]
            )
            == 0
        )
    assert main(["sweep", str(spec), "--executor", "local", "--quiet", "--out", str(tmp_path / "here.csv")]) == 0
    a, b = read_table(tmp_path / "remote.csv"), read_table(tmp_path / "here.csv")
    assert all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)


def test_on_result_sees_every_job_once_and_may_drop_traces():
    jobs = _grid_jobs(2, 2)
    seen = {}

    def take(i, res):
        seen[i] = res.result.data[-1].copy()
        res.result = None

    for ex in ("local", None):
        seen.clear()
        res = simulate_many(jobs, ex, workers=2, chunk_size=1, on_result=take)
        assert sorted(seen) == list(range(len(jobs)))
        assert all(r.result is None for r in res)
        ref = simulate_many(jobs, "local")
        assert all(np.array_equal(seen[i], ref[i].result.data[-1]) for i in range(len(jobs)))


def test_bad_jobs_and_executors_are_rejected_with_a_clear_message():
    with pytest.raises(ScenarioError, match="unknown field"):
        as_job({"scenario": "test1", "mass": 3})
    with pytest.raises(ScenarioError, match="'scenario' is required"):
        as_job({"vehicle": "bmw_e90_320i"})
    with pytest.raises(SingletrackError, match="executor = 'threads'"):
        simulate_many(["test1"], executor="threads")
    with pytest.raises(singletrack.ParameterError, match="body.mass_kg"):
        simulate_many([Job("test1", overrides={"body.mass_kg": -5.0})], executor="local")
    assert simulate_many([]) == []


# ---- sweep files -------------------------------------------------------------------------------------


def test_grid_is_the_cartesian_product_in_order():
    sw = sweep_from_dict(
        {"scenario": "test1", "grid": {"body.mass_kg": [1200, 1500, 1800], "environment.road_friction": [0.5, 1.0]}}
    )
    assert sw.mode == "grid" and sw.keys == ["body.mass_kg", "environment.road_friction"]
    assert [tuple(p.values()) for p in sw.points] == [
        (1200, 0.5),
        (1200, 1.0),
        (1500, 0.5),
        (1500, 1.0),
        (1800, 0.5),
        (1800, 1.0),
    ]
    assert [j.tag for j in sw.jobs()] == list(range(6))


def test_random_sample_is_seeded_and_within_bounds():
    spec = {
        "scenario": "test1",
        "random": {
            "seed": 3,
            "n": 500,
            "body.mass_kg": {"low": 1300.0, "high": 1700.0},
            "aero.drag_coefficient": [0.25, 0.3],
        },
    }
    a = sweep_from_dict(spec)
    b = sweep_from_dict(spec)
    c = sweep_from_dict({**spec, "random": {**spec["random"], "seed": 4}})
    m = np.asarray([p["body.mass_kg"] for p in a.points])
    assert a.points == b.points and a.points != c.points
    assert len(a.points) == 500 and m.min() >= 1300.0 and m.max() <= 1700.0
    assert 1450 < m.mean() < 1550  # uniform: mean 1500, standard error 5
    assert {p["aero.drag_coefficient"] for p in a.points} == {0.25, 0.3}


@pytest.mark.parametrize(
    "spec, message",
    [
        ({"scenario": "test1", "grid": {"body.mass_kg": [1]}, "colour": 1}, "unknown key 'colour'"),
        ({"scenario": "test1"}, r"exactly one of \[grid\] or \[random\]"),
        ({"scenario": "test1", "grid": {"body.mass": [1200]}}, "'body.mass' is not a numeric vehicle parameter"),
        ({"scenario": "test1", "grid": {"body.mass_kg": [10.0]}}, r"grid.body.mass_kg\[0\] = 10.0: out of range"),
        ({"scenario": "test1", "grid": {"body.mass_kg": []}}, "non-empty list"),
        ({"scenario": "test1", "random": {"n": 5, "body.mass_kg": {"low": 1, "high": 2}}}, "random.seed"),
        (
            {"scenario": "test1", "random": {"seed": 1, "n": 5, "body.mass_kg": {"low": 1500, "high": 1400}}},
            "must not exceed",
        ),
        ({"scenario": "test1", "random": {"seed": 1, "n": 5, "body.mass_kg": "heavy"}}, "low = .., high = .."),
        ({"grid": {"body.mass_kg": [1500]}}, "scenario: required"),
        ({"scenario": "test1", "dt_s": 1.0, "grid": {"body.mass_kg": [1500]}}, "dt_s = 1.0: out of range"),
    ],
)
def test_bad_sweep_files_name_the_key(spec, message):
    with pytest.raises(ScenarioError, match=message):
        sweep_from_dict(spec)


def test_shipped_sweep_files_load():
    mf = load_sweep(SWEEPS / "mass_friction.toml")
    assert len(mf.points) == 200 and mf.keys == ["body.mass_kg", "environment.road_friction"]
    assert Path(mf.scenario).is_file()  # relative to the sweep file
    rs = load_sweep(SWEEPS / "random_sample.toml")
    assert len(rs.points) == 64 and rs.seed == 7


def test_write_table_round_trips_csv_and_parquet(tmp_path):
    cols = {
        "job": np.arange(3, dtype=np.int64),
        "a": np.asarray([0.1, 1 / 3, np.nan]),
        "b": np.asarray([1e-300, -2.5, 7.0]),
    }
    for suffix in (".csv", ".parquet"):
        back = read_table(write_table(cols, tmp_path / f"t{suffix}"))
        assert list(back) == list(cols)
        for k in cols:
            assert np.array_equal(back[k], cols[k], equal_nan=True)
    with pytest.raises(ScenarioError, match=r"\.parquet or \.csv"):
        write_table(cols, tmp_path / "t.xlsx")


# ---- the command -------------------------------------------------------------------------------------


def test_sweep_command_200_job_grid_dask_and_pool_identical(tmp_path, capsys):
    """The issue's acceptance run: 200 jobs mass x road friction, local Dask
    cluster and process pool, identical tables."""
    sweep = SWEEPS / "mass_friction.toml"
    assert main(["sweep", str(sweep), "--workers", "2", "--out", str(tmp_path / "dask.parquet")]) == 0
    err = capsys.readouterr().err
    assert "local Dask cluster" in err and "200/200 jobs" in err
    assert (
        main(
            [
                "sweep",
                str(sweep),
                "--workers",
                "2",
                "--executor",
                "pool",
                "--quiet",
                "--out",
                str(tmp_path / "pool.parquet"),
            ]
        )
        == 0
    )
    a = read_table(tmp_path / "dask.parquet")
    b = read_table(tmp_path / "pool.parquet")
    assert list(a) == ["job", "body.mass_kg", "environment.road_friction", *SUMMARY_NAMES]
    assert len(a["job"]) == 200
    for k in a:
        assert np.array_equal(a[k], b[k], equal_nan=True), k
    # physics sanity on the table: more grip stops shorter (while the brakes lock the wheels)
    locked = a["environment.road_friction"] <= 0.8
    for m in np.unique(a["body.mass_kg"]):
        sel = locked & (a["body.mass_kg"] == m)
        d = a["stopping_distance_m"][sel]
        assert np.all(np.isfinite(d)) and np.all(np.diff(d) < 0)


def test_sweep_command_csv_traces_and_errors(tmp_path, capsys):
    spec = tmp_path / "small.toml"
    spec.write_text('scenario = "reverse"\ndt_s = 0.02\n[grid]\n"body.mass_kg" = [1400, 1600]\n')
    out = tmp_path / "small.csv"
    assert (
        main(
            ["sweep", str(spec), "--executor", "local", "--quiet", "--out", str(out), "--traces", str(tmp_path / "tr")]
        )
        == 0
    )
    table = read_table(out)
    assert table["body.mass_kg"].tolist() == [1400.0, 1600.0]
    tr = singletrack.Result.from_csv(tmp_path / "tr" / "job_00001.csv")
    veh = singletrack.load_vehicle().with_values({"body.mass_kg": 1600})
    assert np.array_equal(tr.data, singletrack.simulate("reverse", vehicle=veh, dt=0.02).data)
    assert (
        main(
            [
                "sweep",
                str(spec),
                "--executor",
                "pool",
                "--workers",
                "2",
                "--quiet",
                "--out",
                str(tmp_path / "p.parquet"),
                "--traces",
                str(tmp_path / "trp"),
            ]
        )
        == 0
    )
    back = read_table(tmp_path / "trp" / "job_00001.parquet")
    assert np.array_equal(np.column_stack([back[n] for n in singletrack.OUTPUT_NAMES]), tr.data)
    capsys.readouterr()
    assert main(["sweep", str(spec), "--out", str(tmp_path / "x.txt")]) == 2
    assert "--out" in capsys.readouterr().err
    assert main(["sweep", str(tmp_path / "missing.toml"), "--out", str(out)]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["sweep", str(spec), "--executor", "pool", "--scheduler", "tcp://127.0.0.1:1", "--out", str(out)]) == 2


def test_a_local_cluster_that_stops_late_costs_a_warning_not_the_sweep(tmp_path, capsys, monkeypatch):
    """On a loaded machine a local Dask cluster's close can time out after every job is in:
    the table is written, the sweep succeeds, one line says what happened."""
    from concurrent.futures import ThreadPoolExecutor

    import singletrack.batch.commands as bc

    class Client(ThreadPoolExecutor):
        def close(self):
            self.shutdown()

    class LateCluster:
        closed = False

        def close(self):
            LateCluster.closed = True
            raise TimeoutError()

    monkeypatch.setattr(bc, "_dask_client", lambda scheduler, workers: (Client(1), LateCluster()))
    spec = tmp_path / "s.toml"
    spec.write_text('scenario = "reverse"\ndt_s = 0.02\n[grid]\n"body.mass_kg" = [1400, 1600]\n')
    assert main(["sweep", str(spec), "--quiet", "--out", str(tmp_path / "s.csv")]) == 0
    err = capsys.readouterr().err
    assert LateCluster.closed and err.count("\n") == 1
    assert "the local Dask cluster did not stop cleanly (TimeoutError: no answer); every job's result is in" in err
    assert read_table(tmp_path / "s.csv")["body.mass_kg"].tolist() == [1400.0, 1600.0]


def test_sweep_without_dask_falls_back_to_the_process_pool(tmp_path, capsys, monkeypatch):
    import singletrack.batch.commands as bc

    monkeypatch.setattr(bc, "_dask_client", lambda scheduler, workers: (None, None))  # as if not installed
    spec = tmp_path / "s.toml"
    spec.write_text('scenario = "reverse"\ndt_s = 0.02\n[grid]\n"body.mass_kg" = [1400, 1600]\n')
    assert main(["sweep", str(spec), "--workers", "1", "--out", str(tmp_path / "s.csv")]) == 0
    err = capsys.readouterr().err
    assert "Dask is not installed" in err and "on process pool" in err
    assert read_table(tmp_path / "s.csv")["body.mass_kg"].tolist() == [1400.0, 1600.0]
