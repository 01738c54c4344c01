"""The compiled kernels of a batch: every job runs ``simulation.RUN_LOOP`` (the loop of
``simulate()``) in chunks of ``CHUNK_ROWS`` rows, each chunk folded into the job's summary
(``SUMMARY_NAMES``) while in cache; the parallel kernel is a numba ``prange`` over the jobs."""

from __future__ import annotations

import math
from functools import partial

import numpy as np

from .._jit import Kernels, get_thread_id, jit, jit_inline, prange
from ..signals import N_INPUTS, Y
from ..simulation import RUN_LOOP

N_CHANNELS = N_INPUTS + 1
#: Rows per call of the simulation loop; a chunk (about 300 kB) is summarised while in cache.
CHUNK_ROWS = 1024

#: Per-job summary columns, computed inside the compiled loop (edge units).
SUMMARY_NAMES = (
    "peak_ay_mps2",  # max |a_y| over the run
    "peak_ax_mps2",  # max a_x (strongest acceleration)
    "min_ax_mps2",  # min a_x (strongest deceleration, negative)
    "max_speed_mps",  # max sqrt(vx^2 + vy^2)
    "final_speed_mps",  # vx of the last row
    "final_distance_m",  # roll-out distance of the last row
    "final_x_m",
    "final_y_m",
    "peak_yaw_rate_dps",  # max |yaw rate|
    "peak_beta_deg",  # max |body slip angle| while moving (> MOVING_MPS; undefined at rest)
    "max_engine_speed_rpm",
    "brake_start_s",  # first row where the brakes apply a force while moving; NaN if none
    "brake_start_speed_mps",  # |vx| at that row (moving: |vx| > MOVING_MPS)
    "stop_time_s",  # first row after brake_start_s with vx == 0; NaN if it never stops
    "stopping_distance_m",  # distance from brake_start_s to stop_time_s; NaN if it never stops
)
N_SUMMARY = len(SUMMARY_NAMES)
M = {n: i for i, n in enumerate(SUMMARY_NAMES)}
(
    M_PEAK_AY,
    M_PEAK_AX,
    M_MIN_AX,
    M_MAX_SPEED,
    M_FINAL_SPEED,
    M_FINAL_DIST,
    M_FINAL_X,
    M_FINAL_Y,
    M_PEAK_YAW,
    M_PEAK_BETA,
    M_MAX_RPM,
    M_BRAKE_T,
    M_BRAKE_V,
    M_STOP_T,
    M_STOP_D,
) = range(N_SUMMARY)

#: Speed above which a car counts as moving when the brake goes on [m/s].
MOVING_MPS = 0.5


@jit
def summarize_rows(out, k0, k1, summary, state):
    """Fold rows k0 ... k1 - 1 of a trace (edge units) into the running summary.

    ``state``: [braking (0/1), stopped (0/1), distance at brake onset]."""
    for k in range(k0, k1):
        ay = abs(out[k, Y.AY_MPS2])
        if ay > summary[M_PEAK_AY]:
            summary[M_PEAK_AY] = ay
        ax = out[k, Y.AX_MPS2]
        if ax > summary[M_PEAK_AX]:
            summary[M_PEAK_AX] = ax
        if ax < summary[M_MIN_AX]:
            summary[M_MIN_AX] = ax
        vx = out[k, Y.VX_MPS]
        vy = out[k, Y.VY_MPS]
        sp = math.sqrt(vx * vx + vy * vy)
        if sp > summary[M_MAX_SPEED]:
            summary[M_MAX_SPEED] = sp
        r = abs(out[k, Y.YAW_RATE_DPS])
        if r > summary[M_PEAK_YAW]:
            summary[M_PEAK_YAW] = r
        beta = abs(out[k, Y.BETA_DEG])
        if sp > MOVING_MPS and beta > summary[M_PEAK_BETA]:
            summary[M_PEAK_BETA] = beta
        if out[k, Y.ENGINE_SPEED_RPM] > summary[M_MAX_RPM]:
            summary[M_MAX_RPM] = out[k, Y.ENGINE_SPEED_RPM]
        dist = out[k, Y.DISTANCE_M]
        if state[0] == 0.0:
            if out[k, Y.BRAKE_FORCE_N] > 0.0 and abs(vx) > MOVING_MPS:
                state[0] = 1.0
                state[2] = dist
                summary[M_BRAKE_T] = out[k, Y.TIME_S]
                summary[M_BRAKE_V] = abs(vx)
        elif state[1] == 0.0 and vx == 0.0:
            state[1] = 1.0
            summary[M_STOP_T] = out[k, Y.TIME_S]
            summary[M_STOP_D] = dist - state[2]


@jit_inline
def _one_scratch():
    """The serial kernel's scratch trace: its only one (it has no thread pool to ask)."""
    return 0


def _batch_body(run_loop, thread_id):
    def batch(
        P, TAB, X0, X, times, values, OFFSETS, HOLD, DRIVER, n_rows, dt, scale, OUT, record, SCRATCH, SUMMARY, path
    ):
        """All jobs of a batch, ``prange`` over the jobs (a plain loop in the serial kernel).
        Each job is ``run_loop`` (the loop of ``simulate()``, so its trace is bit-identical)
        over all rows, called in chunks of ``CHUNK_ROWS`` rows, each folded into the job's
        summary while still in cache. Without traces each thread reuses its own scratch
        trace (``SCRATCH[thread id]``; one, ``SCRATCH[0]``, in the serial kernel).
        ``path`` = (path_x, path_y, PATH_OFFSETS, PATH_PARAMS, PATH_STATE)."""
        path_x, path_y, PATH_OFFSETS, PATH_PARAMS, PATH_STATE = path
        for j in prange(P.shape[0]):
            out = OUT[j] if record else SCRATCH[thread_id()]
            summary = SUMMARY[j]
            offsets = OFFSETS[j]
            cursors = offsets[:N_CHANNELS].copy()
            driver_state = np.zeros(1)
            state = np.zeros(3)
            for i in range(N_SUMMARY):
                summary[i] = 0.0
            summary[M_MIN_AX] = math.inf
            summary[M_PEAK_AX] = -math.inf
            summary[M_BRAKE_T] = math.nan
            summary[M_BRAKE_V] = math.nan
            summary[M_STOP_T] = math.nan
            summary[M_STOP_D] = math.nan
            model = (P[j], TAB[j])
            run_state = (X0[j], X[j])
            channels = (times, values, offsets, HOLD[j], DRIVER[j] != 0)
            carry = (cursors, driver_state)
            job_path = (
                path_x[PATH_OFFSETS[j] : PATH_OFFSETS[j + 1]],
                path_y[PATH_OFFSETS[j] : PATH_OFFSETS[j + 1]],
                PATH_PARAMS[j],
                PATH_STATE[j],
            )
            k0 = 0
            while k0 < n_rows:
                k1 = min(n_rows, k0 + CHUNK_ROWS)
                run_loop(model, run_state, channels, (k0, k1), dt, scale, out, carry, job_path)
                summarize_rows(out, k0, k1, summary, state)
                k0 = k1
            last = n_rows - 1
            summary[M_FINAL_SPEED] = out[last, Y.VX_MPS]
            summary[M_FINAL_DIST] = out[last, Y.DISTANCE_M]
            summary[M_FINAL_X] = out[last, Y.X_M]
            summary[M_FINAL_Y] = out[last, Y.Y_M]

    return batch


#: A batch, one kernel per model: ``BATCH[parallel][model_name(p)]``. The serial kernel is
#: safe where many threads of one process call it at once (a multi-threaded Dask worker),
#: which numba's default threading layer does not allow for a parallel kernel.
BATCH = {
    True: Kernels(partial(_batch_body, thread_id=get_thread_id), "batch_parallel", RUN_LOOP, parallel=True),
    False: Kernels(partial(_batch_body, thread_id=_one_scratch), "batch_serial", RUN_LOOP),
}
