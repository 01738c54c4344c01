import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

#: Tests of other files that take about 8 s or more on two cores, marked slow here so that
#: ``pytest -m "not slow"`` is a quick run while working (CI runs everything). Tests written
#: since carry ``@pytest.mark.slow`` themselves.
SLOW_TESTS = frozenset(
    {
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
        "tests/test_validation.py::test_the_battery_passes_on_the_default_car",
    }
)


#: Files whose tests time a real clock against the machine (the 1 kHz server, the browser
#: page's stale controls, the session and stream timeouts): marked serial, and `.ci/test` runs
#: them at normal priority in two lanes (the quiet ones below beside the busy ones), each lane's
#: tests one after another, beside the parallel part at the lowest CPU priority (SCHED_IDLE,
#: nice 19), so another worker's load cannot starve them. A file whose
#: tests only wait on a server, a browser, a lockstep bridge or a compile (each wait a
#: condition with a generous hang guard) runs in the parallel part.
SERIAL_FILES = frozenset(
    {
        "tests/test_drive_browser.py",
        "tests/test_drive_app.py",
        "tests/test_harden_sessions.py",
        "tests/test_harden_udp.py",
        "tests/test_harden_drive_http.py",
        "tests/test_ros2_rclpy.py",
    }
)

#: Single tests of otherwise parallel files that time a real clock (an internal-clock server,
#: a real-time bridge at 50 Hz, a log flushed within a second); the rest of those files runs
#: against lockstep servers or on synthetic data.
SERIAL_TESTS = frozenset(
    {
        "tests/test_realtime.py::test_internal_clock_holds_the_car_while_held_inputs_come_and_not_after",
        "tests/test_realtime.py::test_input_loss_safe_stop_and_recovery_then_replay",
        "tests/test_realtime.py::test_flood_of_valid_datagrams_for_10_s",
        "tests/test_realtime.py::test_log_survives_kill_9_and_replays",
        "tests/test_realtime.py::test_cockpit_streams_to_an_internal_clock_server",
        "tests/test_realtime.py::test_internal_clock_loop_keeps_running_through_malformed_datagrams",
        "tests/test_drive_surfaces.py::test_the_frictions_under_the_axles_are_forwarded_and_pause_freezes_the_car",
        "tests/test_drive_surfaces.py::test_drive_ghost_starts_the_session_with_the_logs_best_lap",
        "tests/test_track_elevation.py::test_the_drive_sends_the_road_heights_and_the_page_gets_them",
        "tests/test_ros2.py::test_realtime_cockpit_throttle_drives_the_car_and_silence_stops_it",
        "tests/test_ros2_bag.py::test_realtime_bag_closed_on_sigterm_has_every_publish_round",
        # the drive's session: a 1 kHz server child whose silence for 2 s (SESSION_LOST_S) or the
        # owner's for its session timeout starts a new session, and watchdogs of 0.1-0.3 s
        "tests/test_drive_session.py::test_a_page_opened_10_s_after_start_drives_and_a_reload_drives_again",
        "tests/test_drive_session.py::test_a_page_opened_after_a_closed_one_and_the_session_timeout_drives",
        "tests/test_drive_session.py::test_a_second_tab_watches_and_takes_the_car_when_the_driver_leaves",
        "tests/test_drive_session.py::test_a_session_the_server_ended_is_started_again_without_a_restart",
        "tests/test_drive_session.py::test_an_ended_session_is_started_again_and_the_log_still_replays",
        "tests/test_drive_session.py::test_a_dead_session_logs_one_refused_line_not_one_per_datagram",
        "tests/test_drive_session.py::test_the_safe_stop_warning_only_once_the_owner_has_driven",
    }
)

#: Clock tests that keep little of a core busy (a 1 kHz server and its UDP, HTTP or DDS client;
#: no browser, no flood): `.ci/test` runs them in a second clock lane (``-m "serial and
#: quiet_clock"``) beside the busy ones (the browser's, the 10 s flood), both at normal priority.
#: A clock test not listed here runs in the busy lane. (With the quiet lane beside it the
#: browser's tests take longer, up to about 4x on a loaded CI run, still far inside their
#: waits' guards; the longest lane about 155 s instead of one lane's 240.)
QUIET_CLOCK_FILES = frozenset(
    {
        "tests/test_drive_app.py",
        "tests/test_harden_sessions.py",
        "tests/test_harden_udp.py",
        "tests/test_ros2_rclpy.py",
    }
)
QUIET_CLOCK_TESTS = frozenset(
    {
        "tests/test_realtime.py::test_internal_clock_holds_the_car_while_held_inputs_come_and_not_after",
        "tests/test_realtime.py::test_input_loss_safe_stop_and_recovery_then_replay",
        "tests/test_realtime.py::test_log_survives_kill_9_and_replays",
        "tests/test_realtime.py::test_cockpit_streams_to_an_internal_clock_server",
        "tests/test_realtime.py::test_internal_clock_loop_keeps_running_through_malformed_datagrams",
        "tests/test_ros2.py::test_realtime_cockpit_throttle_drives_the_car_and_silence_stops_it",
        "tests/test_ros2_bag.py::test_realtime_bag_closed_on_sigterm_has_every_publish_round",
    }
)

#: The parallel part's longest files (wall time on two cores), longest first: they are handed
#: to the workers first, so that no long file starts last and runs on alone at the end
#: (`.ci/test` passes --no-loadscope-reorder, which would sort the files by their count of tests).
LONG_FILES = (
    "tests/test_doc_blocks.py",
    "tests/test_drive_view3d.py",
    "tests/test_validation.py",
    "tests/test_jit_equality.py",
    "tests/test_compile_notice.py",
    "tests/test_ros2.py",
    "tests/test_batch.py",
    "tests/test_cue_tune.py",
    "tests/test_cue_limits.py",
    "tests/test_drive_session.py",
)

#: Files whose tests share no module fixture and together run longer than any other file (each
#: test runs the blocks of one page): under --dist loadfile each of their tests is a work unit
#: of its own, so that the pages run on all workers.
SPLIT_FILES = frozenset({"tests/test_doc_blocks.py"})

try:
    from xdist.scheduler import LoadFileScheduling
except ImportError:  # no pytest-xdist: no hook for it either
    LoadFileScheduling = None

if LoadFileScheduling is not None:

    class _LoadFileSplitting(LoadFileScheduling):
        """--dist loadfile, but a test of SPLIT_FILES is a work unit by itself."""

        def _split_scope(self, nodeid):
            scope = super()._split_scope(nodeid)
            return nodeid if scope in SPLIT_FILES else scope

    def pytest_xdist_make_scheduler(config, log):
        if config.getvalue("dist") == "loadfile":
            return _LoadFileSplitting(config, log)
        return None


def pytest_configure(config):
    """On the xdist controller only (not in a worker, not without -n): compile the kernels the
    tests use once, before the workers start (tools/warm_cache.py), so that two workers never
    compile the same kernel cold at once. A few seconds on a warm cache."""
    if hasattr(config, "workerinput") or not getattr(config.option, "numprocesses", None):
        return
    if os.environ.get("SINGLETRACK_WARM_CACHE", "1") == "0":
        return
    from script_helpers import load_script

    load_script("tools/warm_cache.py").warm(log=lambda line: None)


def pytest_unconfigure(config):
    """The last thing a pytest process does: freeze its objects, so that the interpreter's exit
    does not walk them all for cycles (about 1 s per process with the model and numba loaded)."""
    import gc

    gc.freeze()


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.nodeid.split("[")[0] in SLOW_TESTS:
            item.add_marker(pytest.mark.slow)
        path, name = item.nodeid.split("::")[0], item.nodeid.split("[")[0]
        if path in SERIAL_FILES or name in SERIAL_TESTS:
            item.add_marker(pytest.mark.serial)
            if path in QUIET_CLOCK_FILES or name in QUIET_CLOCK_TESTS:
                item.add_marker(pytest.mark.quiet_clock)
    rank = {name: i for i, name in enumerate(LONG_FILES)}
    items.sort(key=lambda item: rank.get(item.nodeid.split("::")[0], len(rank)))  # stable: the rest keep their order


@pytest.fixture(scope="session")
def warm_start():
    """Starts ``python`` children warm (tests/warm_start.py): for the tests whose children run a
    program, not those that test a process's own start."""
    import shutil
    import tempfile
    from pathlib import Path

    from warm_start import WarmStarter

    folder = Path(tempfile.mkdtemp(prefix="singletrack-warm-"))  # short: a socket's path has at most 107 bytes
    starter = WarmStarter(folder)
    yield starter
    starter.close()
    shutil.rmtree(folder, ignore_errors=True)
