"""Write the built-in track files (src/singletrack/data/tracks/*.toml).

The handling circuit is built like a turtle walk from straights and constant-radius arcs
(the arc angles sum to 360 deg); the lengths of two non-parallel straights are solved so
the loop closes exactly. Its back straight (the 250 m one) carries a crest: the road rises
and falls as a raised cosine (``HILL``), so the drive's road heights pitch the car. The
skidpad is a 40 m circle (ISO 4138 allows any radius of at least 30 m; 40 m is common).
The lane change is ISO 3888-1 for the E90's 1.817 m width, its centre line the reference
path of the validation's lane-change driver.

Run: python scripts/make_tracks.py
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from singletrack.validation.dlc import DoubleLaneChange

OUT = Path(__file__).resolve().parents[1] / "src" / "singletrack" / "data" / "tracks"
SPACING_M = 4.0
E90_WIDTH_M = 1.817  # BMW E90 body width without mirrors
#: Beside the road of the circuit and the skidpad: grass (docs/tracks.md "Surfaces").
GRASS_MU = 0.4
#: The skidpad's wet half (from the east end of the circle, anticlockwise to its west end).
WET_MU = 0.5

#: The circuit's crest: (start on the back straight [m from its beginning], length [m], height [m]).
#: Its steepest grade is pi * height / length (6.3 %).
HILL = (25.0, 200.0, 4.0)

# ("S", length or None for solved) or ("A", radius, angle deg, + left)
CIRCUIT = [
    ("S", None),
    ("A", 90.0, 90.0),
    ("S", 250.0),
    ("A", 40.0, 120.0),
    ("S", 120.0),
    ("A", 70.0, -60.0),
    ("S", None),
    ("A", 30.0, 150.0),
    ("S", 160.0),
    ("A", 120.0, -45.0),
    ("A", 55.0, 105.0),
]


def walk(segments, free):
    """Points of the walk with the free straights' lengths; returns points and end."""
    x = y = h = 0.0
    pts = [(x, y)]
    k = 0
    for seg in segments:
        if seg[0] == "S":
            length = seg[1] if seg[1] is not None else free[k]
            if seg[1] is None:
                k += 1
            n = max(1, int(round(length / SPACING_M)))
            for i in range(1, n + 1):
                pts.append((x + math.cos(h) * length * i / n, y + math.sin(h) * length * i / n))
            x, y = pts[-1]
        else:
            _, r, ang = seg
            a = math.radians(ang)
            n = max(2, int(round(abs(a) * r / SPACING_M)))
            cx = x - math.sin(h) * r * math.copysign(1, a)
            cy = y + math.cos(h) * r * math.copysign(1, a)
            phi0 = math.atan2(y - cy, x - cx)
            for i in range(1, n + 1):
                phi = phi0 + a * i / n
                pts.append((cx + r * math.cos(phi), cy + r * math.sin(phi)))
            x, y = pts[-1]
            h += a
    return np.array(pts), np.array([x, y])


def circuit_points():
    base_pts, end0 = walk(CIRCUIT, [0.0, 0.0])
    _, end1 = walk(CIRCUIT, [1.0, 0.0])
    _, end2 = walk(CIRCUIT, [0.0, 1.0])
    m = np.column_stack([end1 - end0, end2 - end0])
    free = np.linalg.solve(m, -end0)
    assert np.all(free > 20.0), free
    pts, end = walk(CIRCUIT, list(free))
    assert np.hypot(*end) < 1e-6, end
    return pts[:-1], free  # the closed track joins the last point to the first


def circuit_elevation(points, free):
    """The road height at each point of the circuit: 0, but the raised-cosine crest ``HILL``
    on the back straight (its beginning at the first straight plus the 90 m, 90 deg arc)."""
    start, length, height = HILL
    s0 = free[0] + 90.0 * math.pi / 2 + start
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    phase = np.clip((s - s0) / length, 0.0, 1.0)
    return 0.5 * height * (1.0 - np.cos(2.0 * math.pi * phase))


def fmt(points):
    return "[\n" + "".join(f"  [{x:.3f}, {y:.3f}],\n" for x, y in points) + "]"


def write(name, description, closed, width, centre, cones, start, surfaces="", elevation=None):
    heights = "" if elevation is None else "elevation_m = [\n" + "".join(f"  {z:.3f},\n" for z in elevation) + "]\n"
    text = (
        f"# Built-in track, written by scripts/make_tracks.py.\n"
        f'schema_version = 1\nname = "{name}"\ndescription = "{description}"\n'
        f"closed = {'true' if closed else 'false'}\nwidth_m = {width}\n"
        f"centre_line_m = {fmt(centre)}\n"
        f"cones_m = {fmt(cones)}\n{heights}"
        f"\n[start]\nx_m = {start[0]:.3f}\ny_m = {start[1]:.3f}\nheading_deg = {start[2]:.3f}\n"
        f"{surfaces}"
    )
    (OUT / f"{name}.toml").write_text(text, encoding="utf-8")


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    c, free = circuit_points()
    length = float(np.sum(np.hypot(*np.diff(np.vstack([c, c[:1]]), axis=0).T)))
    grass = f'\n[off_road]\nkind = "grass"\nmu = {GRASS_MU}\n'
    write(
        "handling_circuit",
        f"handling circuit, {length:.0f} m, radii 30-120 m, 8 m wide, a {HILL[2]:g} m crest on the back straight",
        True,
        8.0,
        c,
        [],
        (0, 0, 0),
        grass,
        circuit_elevation(c, free),
    )
    r = 40.0
    phi = np.linspace(-math.pi / 2, 1.5 * math.pi, 64, endpoint=False)
    circle = np.column_stack([r * np.cos(phi), r + r * np.sin(phi)])
    cone_phi = np.linspace(0, 2 * math.pi, 32, endpoint=False)
    cones = np.vstack([np.column_stack([(r + s) * np.cos(cone_phi), r + (r + s) * np.sin(cone_phi)]) for s in (-3, 3)])
    wet = (
        f'\n[[surface]]\nname = "wet_half"\nkind = "wet"\nmu = {WET_MU}\ncentre_m = [0.0, {r}]\n'
        f"inner_radius_m = {r - 3.0}\nouter_radius_m = {r + 3.0}\nfrom_deg = 0.0\nto_deg = 180.0\n"
    )
    write(
        "skidpad",
        "skidpad: 40 m radius circle, 6 m wide, driven anticlockwise, its far half wet",
        True,
        6.0,
        circle,
        cones,
        (0, 0, 0),
        grass + wet,
    )
    dlc = DoubleLaneChange(E90_WIDTH_M)
    path = np.array(dlc.path(step=2.0))
    cx, cy = dlc.cones()
    write(
        "iso3888_lane_change",
        "ISO 3888-1 double lane change for a 1.817 m wide car, lane 1 starts at x = 0",
        False,
        7.0,
        path,
        np.column_stack([cx, cy]),
        (-100.0, 0.0, 0.0),
    )


if __name__ == "__main__":
    main()
