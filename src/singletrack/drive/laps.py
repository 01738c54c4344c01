"""The drive's lap book: validity of the lap under way, the best lap, the delta to it, the ghost.

On top of :class:`singletrack.tracks.LapTimer`, which finds the laps; here the drive page's
bookkeeping of them (docs/drive.md "Surfaces, off the track, laps, the ghost and pause").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..tracks import LapTimer

#: A lap's trace keeps at most this many poses (30 min at the drive's 100 Hz); a longer lap is
#: timed but never the best one (its ghost would jump).
MAX_TRACE_POINTS = 180_000


@dataclass(frozen=True)
class LapTrace:
    """One lap as it was driven: lap time, distance from the start line, pose (the ghost)."""

    time_s: np.ndarray  # from the start of the lap, increasing
    s_m: np.ndarray  # distance along the centre line from the start line, continuous
    x_m: np.ndarray
    y_m: np.ndarray
    yaw_rad: np.ndarray  # unwrapped, so it interpolates through ±180 deg

    @property
    def lap_s(self) -> float:
        return float(self.time_s[-1])

    @cached_property
    def _first_reach(self) -> tuple[np.ndarray, np.ndarray]:
        """(s, t) where the lap first got farther along than ever before (increasing s)."""
        reach = np.maximum.accumulate(self.s_m)
        keep = np.concatenate([[True], reach[1:] > reach[:-1]])
        return reach[keep], self.time_s[keep]

    def time_at(self, s_m: float) -> float:
        """When this lap first came ``s_m`` along (held at its ends)."""
        s, t = self._first_reach
        return float(np.interp(s_m, s, t))

    def pose_at(self, time_s: float) -> tuple[float, float, float]:
        """(x, y, yaw) at ``time_s`` into the lap (held at its ends)."""
        t = self.time_s
        return (
            float(np.interp(time_s, t, self.x_m)),
            float(np.interp(time_s, t, self.y_m)),
            float(math.remainder(float(np.interp(time_s, t, self.yaw_rad)), 2 * math.pi)),
        )


@dataclass
class LapBook:
    """On top of a :class:`LapTimer`: whether the lap under way is valid (it is not once the car
    has been off the track), the best valid lap (its trace drives the ghost) and the delta to it.

    ``best`` outlives ``reset``: it is the session's best lap, or the one it was given.
    """

    timer: LapTimer
    best: LapTrace | None = None
    valid: bool = True
    laps_valid: list[bool] = field(default_factory=list)
    _trace: list[tuple[float, float, float, float, float]] = field(default_factory=list)
    _s_cont: float | None = None
    _overflow: bool = False  # this lap's trace is full (MAX_TRACE_POINTS)

    def reset(self) -> None:
        self.timer.reset()
        self.laps_valid = []
        self.valid = True
        self._trace = []
        self._s_cont = None
        self._overflow = False

    def _distance(self, x_m: float, y_m: float) -> float:
        """Distance from the start line, unwrapped across the line on a closed track."""
        s = self.timer.rel_s(x_m, y_m)
        track = self.timer.track
        if not track.closed:
            return s
        if self._s_cont is None:
            return math.remainder(s, track.length_m)
        return self._s_cont + math.remainder(s - self._s_cont, track.length_m)

    def update(
        self, time_s: float, x_m: float, y_m: float, yaw_rad: float, speed_mps: float, off_track: bool
    ) -> float | None:
        """Feed one pose; returns a lap time when one has just ended (valid or not)."""
        done = self.timer.update(time_s, x_m, y_m, speed_mps)
        if self.timer.t_start_s is None:
            return None
        s = self._distance(x_m, y_m)
        if self._trace:
            yaw_rad = self._trace[-1][4] + math.remainder(yaw_rad - self._trace[-1][4], 2 * math.pi)
        if done is not None:
            self._trace.append((done, s, x_m, y_m, yaw_rad))
            if off_track:
                self.valid = False
            self.laps_valid.append(self.valid)
            whole = len(self._trace) >= 2 and not self._overflow
            if self.valid and whole and (self.best is None or done < self.best.lap_s):
                self.best = _trace_of(self._trace)
            self.valid = not off_track
            self._overflow = False
            if self.timer.finished:
                self._trace = []
                return done
            s -= self.timer.track.length_m
            self._trace = [(0.0, s, x_m, y_m, yaw_rad)]
            self._s_cont = s
            return done
        if off_track:
            self.valid = False
        pose = (time_s - self.timer.t_start_s, s, x_m, y_m, yaw_rad)
        if len(self._trace) < MAX_TRACE_POINTS:
            self._trace.append(pose)
        else:  # the newest pose still gives the delta; the lap can no longer be the best
            self._overflow = True
            self._trace[-1] = pose
        self._s_cont = s
        return None

    def delta_s(self) -> float | None:
        """The lap under way's time minus the best lap's time at the same distance, at the
        newest pose fed (both the time and the distance of that pose)."""
        if self.best is None or not self._trace:
            return None
        lap_t, s = self._trace[-1][0], self._trace[-1][1]
        return lap_t - self.best.time_at(s)

    def ghost(self, time_s: float) -> tuple[float, float, float] | None:
        """The best lap's pose at the time of the lap under way (its start pose before the clock runs)."""
        if self.best is None or self.timer.finished:
            return None
        return self.best.pose_at(self.timer.current_s(time_s))


def _trace_of(rows: list[tuple[float, float, float, float, float]]) -> LapTrace:
    a = np.array(rows, dtype=float)
    return LapTrace(a[:, 0].copy(), a[:, 1].copy(), a[:, 2].copy(), a[:, 3].copy(), a[:, 4].copy())
