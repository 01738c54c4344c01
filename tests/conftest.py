import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

#: Tests of other files that take about 8 s or more on two cores, marked slow here so that
#: ``pytest -m "not slow"`` is a quick run while working (CI runs everything). Tests written
#: since carry ``@pytest.mark.slow`` themselves.
SLOW_TESTS = frozenset(
    {
        "tests/test_jit_equality.py::test_read_only_package_uses_user_cache_and_read_only_home_still_runs",
        "tests/test_batch.py::test_batch_traces_are_bit_identical_to_simulate_on_every_builtin_scenario",
        "tests/test_batch.py::test_dask_client_and_scheduler_address_give_the_same_results",
        "tests/test_batch.py::test_sweep_command_200_job_grid_dask_and_pool_identical",
        "tests/test_batch.py::test_process_pool_default_and_given_executors_agree_with_local",
        "tests/test_cli.py::test_run_test1_writes_every_column_and_figures",
        "tests/test_realtime.py::test_flood_of_valid_datagrams_for_10_s",
        "tests/test_realtime.py::test_log_survives_kill_9_and_replays",
        "tests/test_realtime.py::test_cli_serve_and_cockpit_reproduce_run_byte_for_byte",
        "tests/test_realtime.py::test_internal_clock_loop_keeps_running_through_malformed_datagrams",
        "tests/test_validation.py::test_report_has_the_table_and_one_readable_figure_per_check",
        "tests/test_validation.py::test_quick_battery_passes_on_the_default_car",
    }
)


#: Files whose tests time a real clock against the machine (the 1 kHz server, the browser
#: page, stale-control timeouts): marked serial, and `.ci/test` runs them after the parallel
#: part, alone on the machine, so another worker's load cannot starve them.
SERIAL_FILES = frozenset(
    {
        "tests/test_drive_browser.py",
        "tests/test_compile_notice.py",
        "tests/test_drive_view3d.py",
        "tests/test_drive_app.py",
        "tests/test_realtime.py",
        "tests/test_harden_lateness.py",
        "tests/test_harden_sessions.py",
        "tests/test_motion_live.py",
        "tests/test_cue_fade.py",
        "tests/test_harden_udp.py",
        "tests/test_harden_drive_http.py",
        "tests/test_drive_session.py",
        "tests/test_drive_surfaces.py",
        "tests/test_track_elevation.py",
        "tests/test_ros2.py",
        "tests/test_ros2_bag.py",
        "tests/test_ros2_rclpy.py",
    }
)


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.nodeid.split("[")[0] in SLOW_TESTS:
            item.add_marker(pytest.mark.slow)
        if item.nodeid.split("::")[0] in SERIAL_FILES:
            item.add_marker(pytest.mark.serial)
