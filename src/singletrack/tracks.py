"""Tracks: a centre line, a width, cones and a start pose, read from TOML.

The drive page draws them, the gym environments follow them, and both count progress and
cones with the same functions (this module sits on the top level, under both). A track file
(``docs/tracks.md`` gives the format)::

    schema_version = 1
    name = "skidpad"
    description = "..."
    closed = true                 # the centre line is a loop (last point joins the first)
    width_m = 6.0                 # road width, centred on the centre line
    centre_line_m = [[x, y], ...] # metres, the global frame of the model's x_m, y_m
    cones_m = [[x, y], ...]       # optional
    elevation_m = [z, ...]        # optional: road height at each centre-line point [m]
    [off_road]                    # optional: the friction beside the road
    kind = "grass"
    mu = 0.45
    [[surface]]                   # optional, any number: friction zones
    name = "puddle"
    kind = "wet"
    mu = 0.5
    polygon_m = [[x, y], ...]     # or a ring: centre_m, inner_radius_m, outer_radius_m
    [start]
    x_m = 0.0
    y_m = 0.0
    heading_deg = 0.0

The centre line is a polyline; arc length ``s`` runs from its first point (for a closed track
through the closing segment back to it, then wraps); the lateral offset is positive to the
left of the direction of travel (ISO 8855, like ``y``). The projection of a point onto it is
written once, compiled (:func:`segment_projection`, :func:`nearest_segment`, :func:`project_global`,
:func:`project_local` on the rows of :func:`track_rows`): ``Track.project``, the gym's kernel
and the scenario path driver all use it.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from ._jit import jit, jit_inline
from .errors import SingletrackError
from .files import builtin_names, builtin_or_path_toml

SCHEMA_VERSION = 1
NAME_PATTERN = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]{0,63}$")
MAX_POINTS = 100_000
#: Coordinates beyond this are refused [m] (a typo, not a track).
MAX_COORDINATE_M = 1e6
TOP_KEYS = {
    "schema_version",
    "name",
    "description",
    "closed",
    "width_m",
    "centre_line_m",
    "cones_m",
    "start",
    "surface",
    "off_road",
    "elevation_m",
}
START_KEYS = {"x_m", "y_m", "heading_deg"}
#: What a friction zone may be; the page colours them by kind.
SURFACE_KINDS = ("wet", "ice", "gravel", "grass")
#: A zone's friction: the range of the road_friction_front/_rear inputs it is sent as.
MU_RANGE = (0.01, 1.5)
SURFACE_KEYS = {"name", "kind", "mu", "polygon_m", "centre_m", "inner_radius_m", "outer_radius_m", "from_deg", "to_deg"}
RING_KEYS = ("centre_m", "inner_radius_m", "outer_radius_m", "from_deg", "to_deg")
OFF_ROAD_KEYS = {"kind", "mu"}
MAX_SURFACES = 100
MAX_RING_RADIUS_M = 10_000.0
#: A ring's arcs are drawn and tested as chords of at most this angle [deg] (1 cm on a 43 m circle).
RING_STEP_DEG = 2.5
#: Road heights beyond this are refused [m] (the range of the z_* road-height inputs).
MAX_ELEVATION_M = 1e4
#: The steepest grade between two centre-line points (rise over run).
MAX_GRADE = 0.30


# ---- the compiled geometry: track rows and the projection ------------------------------------
#: Rows of :func:`track_rows`, the track as compiled code reads it (one column per segment).
TR_X = 0
TR_Y = 1
TR_DX = 2
TR_DY = 3
TR_LEN = 4
TR_S = 5
TR_CURV = 6
TR_INV_LEN2 = 7  # 1 / length^2
TR_UX = 8  # unit direction
TR_UY = 9
TR_HEADING = 10  # direction [rad]
TR_N = 11


def track_rows(t: Track) -> np.ndarray:
    """The track as compiled code reads it (rows ``TR_*``)."""
    rows = np.zeros((TR_N, len(t.seg_x_m)))
    rows[TR_X] = t.seg_x_m
    rows[TR_Y] = t.seg_y_m
    rows[TR_DX] = t.seg_dx_m
    rows[TR_DY] = t.seg_dy_m
    rows[TR_LEN] = t.seg_len_m
    rows[TR_S] = t.s_m
    rows[TR_CURV] = t.curvature_1pm
    rows[TR_INV_LEN2] = 1.0 / t.seg_len_m**2
    rows[TR_UX] = t.seg_dx_m / t.seg_len_m
    rows[TR_UY] = t.seg_dy_m / t.seg_len_m
    rows[TR_HEADING] = np.arctan2(rows[TR_UY], rows[TR_UX])
    return rows


@jit_inline
def segment_projection(px, py, x0, y0, dx, dy, inv_len2):
    """(squared distance, t in [0, 1]) of the point (px, py) projected on the segment from
    (x0, y0) along (dx, dy), ``inv_len2`` = 1 / (dx^2 + dy^2): the one point-on-polyline step
    of the tracks, the gym and the path driver."""
    rx = px - x0
    ry = py - y0
    t = (rx * dx + ry * dy) * inv_len2
    if t < 0.0:
        t = 0.0
    elif t > 1.0:
        t = 1.0
    ex = rx - t * dx
    ey = ry - t * dy
    return ex * ex + ey * ey, t


@jit_inline
def _segment_distance(line, j, px, py):
    """(squared distance, t in [0, 1]) of (px, py) to segment j of ``line``: the track rows, or a
    polyline's points as a tuple ``(xs, ys)`` (the path driver's path, which has no rows; the
    compiler picks the branch by the argument's type)."""
    if isinstance(line, tuple):
        xs, ys = line
        x0 = xs[j]
        y0 = ys[j]
        dx = xs[j + 1] - x0
        dy = ys[j + 1] - y0
        ll = dx * dx + dy * dy
        return segment_projection(px, py, x0, y0, dx, dy, 1.0 / ll if ll > 0.0 else 0.0)
    return segment_projection(
        px, py, line[TR_X, j], line[TR_Y, j], line[TR_DX, j], line[TR_DY, j], line[TR_INV_LEN2, j]
    )


@jit_inline
def _segment_length(line, j):
    """Length of segment j of ``line`` (as :func:`_segment_distance`) [m]."""
    if isinstance(line, tuple):
        xs, ys = line
        return math.hypot(xs[j + 1] - xs[j], ys[j + 1] - ys[j])
    return line[TR_LEN, j]


@jit_inline
def _segment_count(line):
    if isinstance(line, tuple):
        return line[0].shape[0] - 1
    return line.shape[1]


@jit_inline
def _projection_of(tr, j, t, px, py):
    """(arc length, lateral offset + left, path heading) of (px, py) on segment j at t."""
    lateral = tr[TR_UX, j] * (py - tr[TR_Y, j]) - tr[TR_UY, j] * (px - tr[TR_X, j])
    return tr[TR_S, j] + t * tr[TR_LEN, j], lateral, tr[TR_HEADING, j]


@jit_inline
def nearest_segment(line, closed, cursor, px, py, back_m, ahead_m, ahead_from_end):
    """(segment, t in [0, 1]) of the segment of ``line`` nearest to (px, py), searched from
    ``back_m`` behind segment ``cursor`` to ``ahead_m`` ahead of it (wrapping on a closed
    line): the one polyline search of the tracks, the gym and the path driver. ``ahead_m``
    counts from the start of segment ``cursor``, or from its end when ``ahead_from_end``; ties
    go to the first segment searched. A car is so followed along its own pass of a line that
    comes close to itself; ``back_m`` 0 never goes back, an infinite ``ahead_m`` from segment 0
    searches the whole line."""
    n = _segment_count(line)
    start = cursor
    back = 0.0
    while back < back_m:
        prev = start - 1
        if prev < 0:
            if not closed:
                break
            prev = n - 1
        if prev == cursor:
            break
        back += _segment_length(line, prev)
        start = prev
    best = cursor
    best_d = math.inf
    best_t = 0.0
    j = start
    passed = False
    ahead = 0.0
    for _ in range(n):
        d, t = _segment_distance(line, j, px, py)
        if d < best_d:
            best_d = d
            best = j
            best_t = t
        if passed or (j == cursor and not ahead_from_end):
            ahead += _segment_length(line, j)
            if ahead > ahead_m:
                break
        if j == cursor:
            passed = True
        j += 1
        if j >= n:
            if not closed:
                break
            j = 0
        if j == start:
            break
    return best, best_t


@jit
def project_global(tr, px, py):
    """Nearest segment over the whole centre line: (segment, s, lateral, heading)."""
    best, t = nearest_segment(tr, False, 0, px, py, 0.0, math.inf, False)
    s, lat, head = _projection_of(tr, best, t, px, py)
    return best, s, lat, head


#: The local projection looks this far back of the last segment [m], and ahead of it this
#: far plus the distance a car at WINDOW_SPEED_MPS covers in a control period.
WINDOW_BACK_M = 10.0
WINDOW_AHEAD_M = 10.0
WINDOW_SPEED_MPS = 100.0


@jit_inline
def project_local(tr, closed, cursor, px, py, ahead_m):
    """Nearest segment within WINDOW_BACK_M behind and ``ahead_m`` ahead of the start of
    segment ``cursor`` (:func:`nearest_segment`): (segment, s, lateral, heading)."""
    best, t = nearest_segment(tr, closed, cursor, px, py, WINDOW_BACK_M, ahead_m, False)
    s, lat, head = _projection_of(tr, best, t, px, py)
    return best, s, lat, head


class TrackError(SingletrackError, ValueError):
    """A track file or track value that cannot be used."""


@dataclass(frozen=True)
class Projection:
    """Where a point lies relative to the centre line."""

    s_m: float  # arc length of the nearest centre-line point
    lateral_m: float  # signed offset, + left of the direction of travel
    heading_rad: float  # direction of the centre line there
    segment: int  # index of the nearest segment


@dataclass(frozen=True)
class Footprint:
    """Where a car stands on the road relative to its CoG: the front axle ``a_m`` ahead along
    the heading, the rear axle ``b_m`` behind, each axle's tyres half its track either side
    (front, rear) [m]. The drive page reads the surfaces and the road heights there."""

    a_m: float
    b_m: float
    half_tracks_m: tuple[float, float] = (0.75, 0.75)

    def axles(self, x_m: float, y_m: float, heading_rad: float) -> tuple[tuple[float, float], tuple[float, float]]:
        """((x, y) of the front axle's centre, (x, y) of the rear one's) for the CoG at this pose."""
        c, s = math.cos(heading_rad), math.sin(heading_rad)
        return (x_m + self.a_m * c, y_m + self.a_m * s), (x_m - self.b_m * c, y_m - self.b_m * s)

    def tyres(self, x_m: float, y_m: float, heading_rad: float) -> list[tuple[float, float]]:
        """(x, y) of the fr, fl, rr, rl tyres for the CoG at this pose (+y of the car is left)."""
        c, s = math.cos(heading_rad), math.sin(heading_rad)
        out = []
        for lon, half in ((self.a_m, self.half_tracks_m[0]), (-self.b_m, self.half_tracks_m[1])):
            for side in (-half, half):
                out.append((x_m + lon * c - side * s, y_m + lon * s + side * c))
        return out


@dataclass(frozen=True)
class Surface:
    """A friction zone: a polygon (even-odd rule) whose road friction is ``mu``."""

    name: str
    kind: str
    mu: float
    polygon_m: np.ndarray = field(repr=False)  # (n, 2), not closed (the last point joins the first)

    @cached_property
    def _box(self) -> tuple[float, float, float, float]:
        p = self.polygon_m
        return float(p[:, 0].min()), float(p[:, 0].max()), float(p[:, 1].min()), float(p[:, 1].max())

    def contains(self, x_m: float, y_m: float) -> bool:
        """Whether (x, y) lies inside (a ray cast: odd crossings of the edges)."""
        x0, x1, y0, y1 = self._box
        if not (x0 <= x_m <= x1 and y0 <= y_m <= y1):
            return False
        xa = self.polygon_m[:, 0]
        ya = self.polygon_m[:, 1]
        xb = np.roll(xa, -1)
        yb = np.roll(ya, -1)
        spans = (ya > y_m) != (yb > y_m)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_cross = xa + (y_m - ya) * (xb - xa) / (yb - ya)
        return bool(np.count_nonzero(spans & (x_m < x_cross)) % 2)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "kind": self.kind, "mu": self.mu, "polygon": self.polygon_m.tolist()}


@dataclass(frozen=True)
class OffRoad:
    """The surface beside the road (farther from the centre line than half the width)."""

    kind: str
    mu: float


@dataclass(frozen=True)
class Track:
    """A validated track with its derived geometry (arc length, headings, curvature)."""

    name: str
    description: str
    closed: bool
    width_m: float
    x_m: np.ndarray
    y_m: np.ndarray
    cones_m: np.ndarray
    start_x_m: float
    start_y_m: float
    start_heading_rad: float
    seg_x_m: np.ndarray = field(repr=False)  # segment start points (closed: includes the closing one)
    seg_y_m: np.ndarray = field(repr=False)
    seg_dx_m: np.ndarray = field(repr=False)
    seg_dy_m: np.ndarray = field(repr=False)
    seg_len_m: np.ndarray = field(repr=False)
    s_m: np.ndarray = field(repr=False)  # arc length at each segment start
    curvature_1pm: np.ndarray = field(repr=False)  # at each segment start (signed, + left turn)
    surfaces: tuple[Surface, ...] = ()  # friction zones, later ones over earlier ones
    off_road: OffRoad | None = None  # the friction beside the road (None: the vehicle's)
    elevation_m: np.ndarray | None = field(default=None, repr=False)  # road height per centre point (None: flat)

    @property
    def length_m(self) -> float:
        return float(self.s_m[-1] + self.seg_len_m[-1])

    @property
    def half_width_m(self) -> float:
        return 0.5 * self.width_m

    def wrap(self, s_m: float) -> float:
        """Arc length folded into [0, length) on a closed track, clipped on an open one."""
        if self.closed:
            return float(s_m % self.length_m)
        return float(min(max(s_m, 0.0), self.length_m))

    @cached_property
    def rows(self) -> np.ndarray:
        """The track as compiled code reads it (:func:`track_rows`)."""
        return track_rows(self)

    def project(self, x_m: float, y_m: float) -> Projection:
        """Nearest point of the centre line to (x, y) (:func:`project_global`)."""
        i, s, lateral, heading = project_global(self.rows, float(x_m), float(y_m))
        return Projection(float(s), float(lateral), float(heading), int(i))

    def point_at(self, s_m: float) -> tuple[float, float, float]:
        """(x, y, heading) of the centre line at arc length s."""
        s = self.wrap(s_m)
        i = int(np.clip(np.searchsorted(self.s_m, s, side="right") - 1, 0, len(self.s_m) - 1))
        t = (s - self.s_m[i]) / self.seg_len_m[i]
        return (
            float(self.seg_x_m[i] + t * self.seg_dx_m[i]),
            float(self.seg_y_m[i] + t * self.seg_dy_m[i]),
            float(math.atan2(self.seg_dy_m[i], self.seg_dx_m[i])),
        )

    def curvature_at(self, s_m: float) -> float:
        """Curvature of the centre line at arc length s [1/m], linear between points."""
        s = self.wrap(s_m)
        if self.closed:
            knots = np.append(self.s_m, self.length_m)
            values = np.append(self.curvature_1pm, self.curvature_1pm[0])
        else:
            knots = self.s_m
            values = self.curvature_1pm
        return float(np.interp(s, knots, values))

    def on_road(self, x_m: float, y_m: float) -> bool:
        return abs(self.project(x_m, y_m).lateral_m) <= self.half_width_m

    def surface_at(self, x_m: float, y_m: float) -> tuple[str, float]:
        """(kind, friction) under the point: the last zone that holds it, else off the road
        the ``off_road`` surface, else ``("road", 0.0)`` (0: the vehicle file's friction)."""
        kind, mu, _ = self.ground(x_m, y_m)
        return kind, mu

    def ground(self, x_m: float, y_m: float) -> tuple[str, float, bool]:
        """(kind, friction, on the road) of the point, with one projection (:meth:`surface_at`)."""
        on_road = self.on_road(x_m, y_m)
        for zone in reversed(self.surfaces):
            if zone.contains(x_m, y_m):
                return zone.kind, zone.mu, on_road
        if self.off_road is not None and not on_road:
            return self.off_road.kind, self.off_road.mu, on_road
        return "road", 0.0, on_road

    def elevation_at(self, x_m: float, y_m: float) -> float:
        """Road height under (x, y) [m]: the centre line's, linear between its points at the
        point's projection, level across the road and beside it (0 on a flat track)."""
        if self.elevation_m is None:
            return 0.0
        p = self.project(x_m, y_m)
        return self.elevation_along(p.s_m, p.segment)

    def axle_ground(
        self, car: Footprint, x_m: float, y_m: float, heading_rad: float
    ) -> tuple[tuple[str, float, bool], tuple[str, float, bool]]:
        """:meth:`ground` under the front and under the rear axle of ``car`` at this pose."""
        front, rear = car.axles(x_m, y_m, heading_rad)
        return self.ground(*front), self.ground(*rear)

    def tyre_heights(
        self, car: Footprint, x_m: float, y_m: float, heading_rad: float
    ) -> tuple[float, float, float, float]:
        """The road height under the fr, fl, rr, rl tyres of ``car`` at this pose [m]."""
        if self.elevation_m is None:
            return (0.0, 0.0, 0.0, 0.0)
        fr, fl, rr, rl = (self.elevation_at(x, y) for x, y in car.tyres(x_m, y_m, heading_rad))
        return fr, fl, rr, rl

    def start_tyre_heights(self, car: Footprint) -> tuple[float, float, float, float]:
        """:meth:`tyre_heights` at the start pose, where a new drive session puts the car."""
        return self.tyre_heights(car, self.start_x_m, self.start_y_m, self.start_heading_rad)

    def elevation_along(self, s_m: float, segment: int) -> float:
        """Road height at arc length s on segment ``segment`` [m]."""
        z = self.elevation_m
        if z is None:
            return 0.0
        j = segment
        t = min(max((s_m - self.s_m[j]) / self.seg_len_m[j], 0.0), 1.0)
        k = (j + 1) % len(z)
        return float(z[j] + t * (z[k] - z[j]))

    def cones_inside(
        self, x_m: float, y_m: float, heading_rad: float, front_m: float, rear_m: float, half_width_m: float
    ) -> np.ndarray:
        """Indices of the cones inside a rectangular body outline at one pose."""
        if len(self.cones_m) == 0:
            return np.zeros(0, dtype=np.int64)
        dx = self.cones_m[:, 0] - x_m
        dy = self.cones_m[:, 1] - y_m
        c, s = math.cos(heading_rad), math.sin(heading_rad)
        lon = dx * c + dy * s
        lat = -dx * s + dy * c
        inside = (lon <= front_m) & (lon >= -rear_m) & (np.abs(lat) <= half_width_m)
        return np.nonzero(inside)[0]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (for the drive page)."""
        return {
            "name": self.name,
            "description": self.description,
            "closed": self.closed,
            "width_m": self.width_m,
            "length_m": self.length_m,
            "centre_line_m": np.column_stack([self.x_m, self.y_m]).tolist(),
            "cones_m": self.cones_m.tolist(),
            "start": {
                "x_m": self.start_x_m,
                "y_m": self.start_y_m,
                "heading_deg": math.degrees(self.start_heading_rad),
            },
            "surfaces": [z.to_dict() for z in self.surfaces],
            "off_road": None if self.off_road is None else {"kind": self.off_road.kind, "mu": self.off_road.mu},
            "elevation_m": None if self.elevation_m is None else self.elevation_m.tolist(),
        }


def builtin_track_names() -> list[str]:
    return builtin_names("tracks")


def builtin_track_descriptions() -> dict[str, str]:
    return {name: load_track(name).description for name in builtin_track_names()}


def load_track(track: str | Path | Track) -> Track:
    """A track by built-in name or path (one-line :class:`TrackError` on any problem)."""
    if isinstance(track, Track):
        return track
    data, label, _ = builtin_or_path_toml("track", "tracks", str(track), TrackError, tag="track ")
    return track_from_dict(data, label)


def _points(data: dict[str, Any], key: str, label: str, minimum: int) -> np.ndarray:
    raw = data.get(key, [])
    if not isinstance(raw, list) or len(raw) > MAX_POINTS:
        raise TrackError(f"{label}: {key} must be a list of at most {MAX_POINTS} [x, y] points")
    out = np.zeros((len(raw), 2))
    for i, point in enumerate(raw):
        ok = isinstance(point, list) and len(point) == 2
        ok = ok and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in point)
        if not ok or not all(math.isfinite(v) and abs(v) <= MAX_COORDINATE_M for v in point):
            raise TrackError(
                f"{label}: {key}[{i}] = {point!r}: must be [x, y] with finite numbers within ±{MAX_COORDINATE_M:g} m"
            )
        out[i] = point
    if len(out) < minimum:
        raise TrackError(f"{label}: {key} has {len(out)} points, needs at least {minimum}")
    return out


def _number(data: dict[str, Any], key: str, label: str, lo: float, hi: float, default: float | None = None) -> float:
    if key not in data:
        if default is None:
            raise TrackError(f"{label}: {key} is missing")
        return default
    v = data[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not lo <= v <= hi:
        raise TrackError(f"{label}: {key} = {v!r}: must be a number in [{lo:g}, {hi:g}]")
    return float(v)


def track_from_dict(data: dict[str, Any], label: str = "<dict>") -> Track:
    """Validate a parsed track file and derive its geometry."""
    unknown = sorted(set(data) - TOP_KEYS)
    if unknown:
        raise TrackError(f"{label}: unknown key '{unknown[0]}' (allowed: {', '.join(sorted(TOP_KEYS))})")
    if data.get("schema_version") != SCHEMA_VERSION:
        raise TrackError(f"{label}: schema_version = {data.get('schema_version')!r}: must be {SCHEMA_VERSION}")
    name = data.get("name")
    if not isinstance(name, str) or not NAME_PATTERN.match(name):
        raise TrackError(
            f"{label}: name = {name!r}: must be 1-64 of letters, digits, '_', '-', '.', not starting with '.'"
        )
    description = data.get("description", "")
    if not isinstance(description, str):
        raise TrackError(f"{label}: description must be a string")
    closed = data.get("closed", False)
    if not isinstance(closed, bool):
        raise TrackError(f"{label}: closed = {closed!r}: must be true or false")
    width = _number(data, "width_m", label, 0.5, 100.0)
    centre = _points(data, "centre_line_m", label, 3 if closed else 2)
    cones = _points(data, "cones_m", label, 0)
    start = data.get("start", {})
    if not isinstance(start, dict):
        raise TrackError(f"{label}: start must be a table with {', '.join(sorted(START_KEYS))}")
    bad = sorted(set(start) - START_KEYS)
    if bad:
        raise TrackError(f"{label}: unknown key 'start.{bad[0]}' (allowed: {', '.join(sorted(START_KEYS))})")
    sx = _number(start, "x_m", f"{label}: start", -MAX_COORDINATE_M, MAX_COORDINATE_M, float(centre[0, 0]))
    sy = _number(start, "y_m", f"{label}: start", -MAX_COORDINATE_M, MAX_COORDINATE_M, float(centre[0, 1]))
    first = math.degrees(math.atan2(centre[1, 1] - centre[0, 1], centre[1, 0] - centre[0, 0]))
    sh = _number(start, "heading_deg", f"{label}: start", -360.0, 360.0, first)
    track = _build(name, description, closed, width, centre, cones, sx, sy, math.radians(sh), label)
    surfaces = _surfaces(data.get("surface", []), label)
    off_road = _off_road(data.get("off_road"), label)
    if surfaces or off_road is not None:
        track = replace(track, surfaces=surfaces, off_road=off_road)
    if "elevation_m" in data:
        track = replace(track, elevation_m=_elevation(data["elevation_m"], track, label))
    return track


def _elevation(raw: Any, track: Track, label: str) -> np.ndarray:
    """The road heights, one per centre-line point, no grade between two points steeper than
    ``MAX_GRADE`` (for a closed track the closing segment too)."""
    n = len(track.x_m)
    if not isinstance(raw, list) or len(raw) != n:
        got = f"{len(raw)} values" if isinstance(raw, list) else repr(raw)
        raise TrackError(f"{label}: elevation_m has {got}: must be a list of {n} heights, one per centre_line_m point")
    z = np.zeros(n)
    for i, v in enumerate(raw):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or abs(v) > MAX_ELEVATION_M:
            raise TrackError(
                f"{label}: elevation_m[{i}] = {v!r}: must be a finite number within ±{MAX_ELEVATION_M:g} m"
            )
        z[i] = v
    rise = np.diff(np.append(z, z[0]) if track.closed else z)
    grade = np.abs(rise) / track.seg_len_m
    if np.any(grade > MAX_GRADE):
        i = int(np.argmax(grade))
        raise TrackError(
            f"{label}: elevation_m[{i}] = {z[i]:g} to elevation_m[{(i + 1) % n}] = {z[(i + 1) % n]:g} m "
            f"over {track.seg_len_m[i]:.3g} m is a {100 * grade[i]:.1f} % grade: must be at most {100 * MAX_GRADE:g} %"
        )
    return z


def _kind_mu(data: dict[str, Any], where: str, default_kind: str | None = None) -> tuple[str, float]:
    kind = data.get("kind", default_kind)
    if kind not in SURFACE_KINDS:
        raise TrackError(f"{where}: kind = {kind!r}: must be one of {', '.join(SURFACE_KINDS)}")
    return str(kind), _number(data, "mu", where, *MU_RANGE)


def _off_road(raw: Any, label: str) -> OffRoad | None:
    if raw is None:
        return None
    if not isinstance(raw, dict):
        raise TrackError(f"{label}: off_road must be a table with {', '.join(sorted(OFF_ROAD_KEYS))}")
    bad = sorted(set(raw) - OFF_ROAD_KEYS)
    if bad:
        raise TrackError(f"{label}: unknown key 'off_road.{bad[0]}' (allowed: {', '.join(sorted(OFF_ROAD_KEYS))})")
    kind, mu = _kind_mu(raw, f"{label}: off_road", "grass")
    return OffRoad(kind, mu)


def _surfaces(raw: Any, label: str) -> tuple[Surface, ...]:
    if not isinstance(raw, list) or len(raw) > MAX_SURFACES or not all(isinstance(z, dict) for z in raw):
        raise TrackError(f"{label}: surface must be a list of at most {MAX_SURFACES} [[surface]] tables")
    out = []
    names: set[str] = set()
    for i, z in enumerate(raw):
        where = f"{label}: surface[{i}]"
        bad = sorted(set(z) - SURFACE_KEYS)
        if bad:
            raise TrackError(f"{where}: unknown key '{bad[0]}' (allowed: {', '.join(sorted(SURFACE_KEYS))})")
        name = z.get("name")
        if not isinstance(name, str) or not NAME_PATTERN.match(name):
            raise TrackError(
                f"{where}: name = {name!r}: must be 1-64 of letters, digits, '_', '-', '.', not starting with '.'"
            )
        if name in names:
            raise TrackError(f"{where}: name = {name!r}: another surface has it already")
        names.add(name)
        kind, mu = _kind_mu(z, where)
        ring = [k for k in RING_KEYS if k in z]
        if "polygon_m" in z and ring:
            raise TrackError(f"{where}: polygon_m and {ring[0]} together: a surface is a polygon or a ring")
        if "polygon_m" in z:
            polygon = _points(z, "polygon_m", where, 3)
            area = 0.5 * abs(
                np.dot(polygon[:, 0], np.roll(polygon[:, 1], -1)) - np.dot(polygon[:, 1], np.roll(polygon[:, 0], -1))
            )
            if area < 1e-3:
                raise TrackError(f"{where}: polygon_m encloses {area:.3g} m^2: must enclose an area")
        elif ring:
            polygon = _ring(z, where)
        else:
            raise TrackError(f"{where}: no shape: give polygon_m, or centre_m, inner_radius_m and outer_radius_m")
        out.append(Surface(name, kind, mu, polygon))
    return tuple(out)


def _ring(z: dict[str, Any], where: str) -> np.ndarray:
    """A ring, or a sector of one from ``from_deg`` anticlockwise to ``to_deg``, as one polygon:
    the outer arc out and the inner arc back (a full ring joins them along one radius, which the
    even-odd rule and a polygon fill both take as the hole)."""
    for key in ("centre_m", "outer_radius_m"):
        if key not in z:
            raise TrackError(f"{where}: {key} is missing (a ring needs centre_m and outer_radius_m)")
    c = z["centre_m"]
    ok = isinstance(c, list) and len(c) == 2
    ok = ok and all(isinstance(v, (int, float)) and not isinstance(v, bool) and abs(v) <= MAX_COORDINATE_M for v in c)
    if not ok or not all(math.isfinite(v) for v in c):
        raise TrackError(
            f"{where}: centre_m = {c!r}: must be one [x, y] point of finite numbers within ±{MAX_COORDINATE_M:g} m"
        )
    cx, cy = float(c[0]), float(c[1])
    outer = _number(z, "outer_radius_m", where, 0.1, MAX_RING_RADIUS_M)
    inner = _number(z, "inner_radius_m", where, 0.0, MAX_RING_RADIUS_M, 0.0)
    if inner >= outer:
        raise TrackError(f"{where}: inner_radius_m = {inner:g}: must be below outer_radius_m = {outer:g}")
    start = _number(z, "from_deg", where, -360.0, 360.0, 0.0)
    end = _number(z, "to_deg", where, -360.0, 720.0, start + 360.0)
    if not start < end <= start + 360.0:
        raise TrackError(f"{where}: to_deg = {end:g}: must be above from_deg = {start:g} and at most 360 beyond it")
    n = max(2, math.ceil((end - start) / RING_STEP_DEG)) + 1
    phi = np.radians(np.linspace(start, end, n))
    out_arc = np.column_stack([cx + outer * np.cos(phi), cy + outer * np.sin(phi)])
    if inner == 0.0:
        back = np.array([[cx, cy]])
    else:
        back = np.column_stack([cx + inner * np.cos(phi[::-1]), cy + inner * np.sin(phi[::-1])])
    return np.vstack([out_arc, back])


def _build(name, description, closed, width, centre, cones, sx, sy, heading, label) -> Track:
    pts = np.vstack([centre, centre[:1]]) if closed else centre
    dx = np.diff(pts[:, 0])
    dy = np.diff(pts[:, 1])
    length = np.hypot(dx, dy)
    if np.any(length < 1e-6):
        i = int(np.argmin(length))
        raise TrackError(f"{label}: centre_line_m[{i}] and the next point coincide: points must be distinct")
    s = np.concatenate([[0.0], np.cumsum(length)[:-1]])
    heading_seg = np.arctan2(dy, dx)
    curvature = np.zeros(len(length))
    turn = np.angle(np.exp(1j * np.diff(heading_seg)))
    curvature[1:] = turn / (0.5 * (length[:-1] + length[1:]))
    if closed:
        turn0 = math.remainder(heading_seg[0] - heading_seg[-1], 2 * math.pi)
        curvature[0] = turn0 / (0.5 * (length[-1] + length[0]))
    else:
        curvature[0] = curvature[1] if len(curvature) > 1 else 0.0
    return Track(
        name=name,
        description=description,
        closed=closed,
        width_m=width,
        x_m=centre[:, 0].copy(),
        y_m=centre[:, 1].copy(),
        cones_m=cones.reshape(-1, 2),
        start_x_m=sx,
        start_y_m=sy,
        start_heading_rad=heading,
        seg_x_m=pts[:-1, 0].copy(),
        seg_y_m=pts[:-1, 1].copy(),
        seg_dx_m=dx,
        seg_dy_m=dy,
        seg_len_m=length,
        s_m=s,
        curvature_1pm=curvature,
    )


@dataclass
class LapTimer:
    """Lap times on a closed track, the run time on an open one, from the car's positions.

    The start line is where the start pose projects on the centre line. The clock starts
    when the car first moves; a lap counts when the car crosses the line forwards after it
    has been on the far half of the track (so rocking back and forth over the line is no
    lap). On an open track the run ends at the end of the centre line.
    """

    track: Track
    moving_mps: float = 0.1
    start_s_m: float = 0.0
    laps: list[float] = field(default_factory=list)
    t_start_s: float | None = None
    finished: bool = False
    _s_prev: float | None = None
    _halfway: bool = False

    def __post_init__(self) -> None:
        self.start_s_m = self.track.project(self.track.start_x_m, self.track.start_y_m).s_m

    def reset(self) -> None:
        self.laps = []
        self.t_start_s = None
        self.finished = False
        self._s_prev = None
        self._halfway = False

    def rel_s(self, x_m: float, y_m: float) -> float:
        """Arc length from the start line (wrapped on a closed track)."""
        s = self.track.project(x_m, y_m).s_m - self.start_s_m
        return s % self.track.length_m if self.track.closed else s

    def update(self, time_s: float, x_m: float, y_m: float, speed_mps: float) -> float | None:
        """Feed one position; returns a lap (or run) time when one has just ended."""
        if self.finished:
            return None
        if self.t_start_s is None:
            if abs(speed_mps) < self.moving_mps:
                return None
            self.t_start_s = time_s
        s = self.rel_s(x_m, y_m)
        length = self.track.length_m
        done = None
        if self.track.closed:
            if 0.35 * length < s < 0.65 * length:
                self._halfway = True
            if self._s_prev is not None and self._halfway and self._s_prev > 0.75 * length and s < 0.25 * length:
                done = time_s - self.t_start_s
                self.laps.append(done)
                self.t_start_s = time_s
                self._halfway = False
        elif s >= length - self.start_s_m - 1.0:
            done = time_s - self.t_start_s
            self.laps.append(done)
            self.finished = True
        self._s_prev = s
        return done

    def current_s(self, time_s: float) -> float:
        """Time of the lap (or run) under way, 0 before the car moves."""
        return 0.0 if self.t_start_s is None or self.finished else time_s - self.t_start_s


@dataclass
class ConeCounter:
    """Cones touched by the car's body outline, each counted once until ``reset``."""

    track: Track
    front_m: float
    rear_m: float
    half_width_m: float
    hit: set[int] = field(default_factory=set)

    def reset(self) -> None:
        self.hit = set()

    def update(self, x_m: float, y_m: float, heading_rad: float) -> list[int]:
        """New cones hit at this pose."""
        inside = self.track.cones_inside(x_m, y_m, heading_rad, self.front_m, self.rear_m, self.half_width_m)
        new = [int(i) for i in inside if int(i) not in self.hit]
        self.hit.update(new)
        return new
