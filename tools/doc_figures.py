"""Regenerate (or check) the figures of README.md and docs/ that the code or a run can give.

A figure is written between marker comments, ``<!-- fig:NAME -->15<!-- /fig -->``; this tool
computes each NAME and rewrites the text between the markers. The counts come from the
registries (the validation battery, the signal lists); the test1 CSV figures from a real
``simulate("test1")`` written with ``Result.to_csv`` (deterministic, about 10 s warm). Figures
that depend on the machine's speed (compile time, step cost) are not here: the docs state them
as measured, with the machine and the date.

    python tools/doc_figures.py           # rewrite the marked figures in place
    python tools/doc_figures.py --check   # exit 1 if one differs from what the code gives
"""

from __future__ import annotations

import functools
import re
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))  # this checkout's code, not an installed one
from generated_files import write_or_check  # noqa: E402  (a sibling script of tools/)

ROOT = Path(__file__).resolve().parents[1]
MARK = re.compile(r"<!-- fig:(?P<name>[a-z0-9_]+) -->(?P<value>.*?)<!-- /fig -->", re.S)


def _grouped(n: int) -> str:
    """100001 -> '100 001' (a space between groups of three, as the docs write counts)."""
    return f"{n:,}".replace(",", " ")


@functools.cache
def _test1_csv() -> tuple[int, int, int]:
    """(bytes, rows, columns) of test1.csv as ``singletrack run test1`` writes it."""
    import singletrack

    result = singletrack.simulate("test1")
    with tempfile.TemporaryDirectory() as tmp:
        path = result.to_csv(Path(tmp) / "test1.csv")
        size = path.stat().st_size
    rows, columns = result.data.shape
    return size, rows, columns


def _validation_checks() -> str:
    from singletrack.validation.checks import ALL_CHECKS

    return str(len(ALL_CHECKS))


def _inputs() -> str:
    from singletrack.signals import INPUTS

    return str(len(INPUTS))


def _outputs() -> str:
    from singletrack.signals import OUTPUTS

    return str(len(OUTPUTS))


def _ordinal(n: int) -> str:
    return f"{n}{ {1: 'st', 2: 'nd', 3: 'rd'}.get(n if n < 20 else n % 10, 'th') }"


def _vehicle_table() -> str:
    """The README's table of ``singletrack vehicle`` for the default car (from ``derive``)."""
    from singletrack.derived import derive
    from singletrack.params import load_vehicle

    vehicle = load_vehicle()
    d = derive(vehicle)
    kmh = [v * 3.6 for v in d.top_speed_per_gear_mps]
    rev = [f"{v:.0f}" for v, why in zip(kmh, d.top_speed_limit_per_gear, strict=True) if why == "rev limit"]
    power = [
        f"{v:.0f} km/h in {_ordinal(g)}"
        for g, (v, why) in enumerate(zip(kmh, d.top_speed_limit_per_gear, strict=True), start=1)
        if why == "power"
    ]
    top = ", ".join(rev) + " km/h (at the rev limit)" if rev else ""
    if power:
        top += (", " if top else "") + " and ".join(power) + " (power)"
    step = float(vehicle.values.get("gearbox.geometric_step", 1.0))
    k = f"{d.understeer_gradient_radpmps2:.3e}".replace("e-0", "e-")
    v_char = d.characteristic_speed_mps
    rows = [
        "| quantity | value |",
        "|---|---|",
        f"| static axle loads | {d.static_load_front_n:.0f} N front, {d.static_load_rear_n:.0f} N rear |",
        f"| axle cornering stiffness (B·C·μ·F_z,static) | {d.cornering_stiffness_front_npr / 1e3:.2f} kN/rad front, "
        f"{d.cornering_stiffness_rear_npr / 1e3:.2f} kN/rad rear |",
        f"| understeer gradient | {d.understeer_gradient_degpg:.3f} deg/g (K = {k} rad s²/m) |",
        f"| characteristic speed | {v_char:.1f} m/s = {v_char * 3.6:.0f} km/h |",
        f"| top speed per gear (full load, level) | {top} |",
        f"| geometric ratio calculator, i_6 = {d.geometric_ratios[-1]:g}, k = {step:g} | "
        + ", ".join(f"{r:.6g}" for r in d.geometric_ratios)
        + " |",
    ]
    return "\n\n" + "\n".join(rows) + "\n\n"  # blank lines: the table is no part of the comments


#: The full battery's results when the caller ran it already (``main(battery=...)``: the test
#: suite runs it once for its own checks and for this comparison).
_GIVEN_BATTERY: list = []


@functools.cache
def _battery_rows() -> tuple[tuple[str, str, str, str, str, str], ...]:
    """The full validation battery's summary rows (check, quantity, reference, measured,
    tolerance, result) on the default car at 1 ms, as ``singletrack validate`` reports them."""
    from singletrack.validation import run_battery
    from singletrack.validation.report import summary_rows

    return tuple(summary_rows(_GIVEN_BATTERY[0] if _GIVEN_BATTERY else run_battery()))


def _validation_table() -> str:
    """Every compared number of the battery: the report's summary table, in docs/validation.md."""
    from singletrack.validation.report import summary_table

    return "\n\n" + "\n".join(summary_table(_battery_rows())) + "\n\n"


#: The README's selection of the battery: (start of the check's title, start of the quantity).
README_VALIDATION = (
    ("Acceleration", "0–100 km/h, automatic"),
    ("Acceleration", "85–120 km/h in 4th"),
    ("Acceleration", "top speed in gear 5"),
    ("Understeer gradient", "understeer gradient K"),
    ("ISO 7401", "response time T_r"),
    ("ISO 7401", "yaw-rate overshoot"),
    ("Wheels", "ABS, dt 1 ms: stop from 100 km/h"),
    ("Wheels", "locked wheels, dt 1 ms: stop"),
    ("Wheels", "launch in 1st, TCS on"),
    ("ISO 3888-1", "cones hit at 80 km/h"),
    ("Coast-down", "time 130 → 20 km/h"),
    ("Low speed", "walking-pace circle radius, forward"),
)


def _validation_readme() -> str:
    """The README's short table: the rows of README_VALIDATION, each the first battery row that matches."""
    from singletrack.validation.report import md_cell

    lines = ["| quantity | model | independent reference |", "|---|---|---|"]
    for check, quantity in README_VALIDATION:
        row = next((r for r in _battery_rows() if r[0].startswith(check) and r[1].startswith(quantity)), None)
        if row is None:
            raise SystemExit(f"doc_figures.py: no validation row {check!r} / {quantity!r}; update README_VALIDATION")
        lines.append("| " + " | ".join(md_cell(x) for x in (row[1], row[3], row[2])) + " |")
    return "\n\n" + "\n".join(lines) + "\n\n"


def _motion_table() -> str:
    """docs/motion.md's table of the cue on the reference drives (the motion_drives check's drives)."""
    from singletrack.params import load_vehicle
    from singletrack.validation.core import Context
    from singletrack.validation.motion_checks import motion_table

    return "\n\n" + "\n".join(motion_table(Context(load_vehicle()))) + "\n\n"


FIGURES: dict[str, Callable[[], str]] = {
    "motion_table": _motion_table,
    "validation_table": _validation_table,
    "validation_readme": _validation_readme,
    "vehicle_table": _vehicle_table,
    "validation_checks": _validation_checks,
    "inputs": _inputs,
    "outputs": _outputs,
    "test1_csv_mb": lambda: f"{_test1_csv()[0] / 1e6:.1f} MB",
    "test1_csv_rows": lambda: _grouped(_test1_csv()[1]),
    "test1_csv_columns": lambda: str(_test1_csv()[2]),
}


def pages() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def rewrite(text: str, where: str) -> str:
    """``text`` with every marked figure recomputed; an unknown name is an error."""

    def one(m: re.Match) -> str:
        name = m.group("name")
        if name not in FIGURES:
            raise SystemExit(f"{where}: unknown figure {name!r}; known: {', '.join(FIGURES)}")
        return f"<!-- fig:{name} -->{FIGURES[name]()}<!-- /fig -->"

    return MARK.sub(one, text)


def targets():
    for path in pages():
        text = path.read_text(encoding="utf-8")
        if MARK.search(text):
            yield path, rewrite(text, str(path.relative_to(ROOT)))


def main(argv: list[str] | None = None, battery: list | None = None) -> int:
    """The command; ``battery``: the results of a full ``run_battery()`` on the default car at
    1 ms that the caller has already (else the battery runs here)."""
    if battery is not None:
        _GIVEN_BATTERY[:] = [battery]
        _battery_rows.cache_clear()
    return write_or_check("doc_figures.py", __doc__.splitlines()[0], targets, argv)


if __name__ == "__main__":
    sys.exit(main())
