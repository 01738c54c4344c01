"""Regenerate (or check) the signal tables of docs/reference/inputs-outputs.md from singletrack.signals.

The page holds the tables between marker comments; everything else on it is prose.

    python tools/signal_tables.py           # rewrite the tables in place
    python tools/signal_tables.py --check   # exit 1 if the page differs from the signal list
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

PAGE = Path(__file__).resolve().parents[1] / "docs" / "reference" / "inputs-outputs.md"

#: Unit suffixes of output names -> the unit written in the table.
SUFFIX_UNITS = (
    ("_mps2", "m/s²"),
    ("_dps2", "deg/s²"),
    ("_mps", "m/s"),
    ("_dps", "deg/s"),
    ("_rpm", "rpm"),
    ("_deg", "deg"),
    ("_nm", "N·m"),
    ("_n", "N"),
    ("_m", "m"),
    ("_s", "s"),
)


def _unit(text: str) -> str:
    return {"1": "–", "m/s^2": "m/s²", "rad/s^2": "rad/s²", "N m": "N·m"}.get(text, text)


def edge_unit(name: str, si_unit: str) -> str:
    """The unit a column is written in: the one its name ends with, else its SI unit."""
    for suffix, unit in SUFFIX_UNITS:
        if name.endswith(suffix):
            return unit
    return _unit(si_unit)


def _number(v: float) -> str:
    return f"{v:g}".replace("-", "−")


def inputs_table() -> str:
    from singletrack.signals import INPUTS, INTEGER_INPUTS

    rows = ["| # | name | range | kind | unit | meaning |", "|---:|---|---|---|---|---|"]
    for i, s in enumerate(INPUTS, 1):
        if s.name in INTEGER_INPUTS:
            kind = "integer, held"
            span = f"{_number(s.lo)} … {_number(s.hi)}" if s.hi - s.lo > 1 else f"{_number(s.lo)} / {_number(s.hi)}"
        else:
            kind = "continuous"
            span = f"{_number(s.lo)} … {_number(s.hi)}"
        rows.append(f"| {i} | `{s.name}` | {span} | {kind} | {_unit(s.unit)} | {s.doc} |")
    return "\n".join(rows)


def outputs_table() -> str:
    from singletrack.signals import OUTPUTS

    rows = ["| # | column | unit | SI unit inside | meaning |", "|---:|---|---|---|---|"]
    for i, s in enumerate(OUTPUTS):
        rows.append(f"| {i} | `{s.name}` | {edge_unit(s.name, s.si_unit)} | {_unit(s.si_unit)} | {s.doc} |")
    return "\n".join(rows)


TABLES = {"inputs": inputs_table, "outputs": outputs_table}


def render(text: str) -> str:
    """``text`` with every marked table replaced by the one generated from the signal list."""
    for key, make in TABLES.items():
        pattern = re.compile(
            rf"(<!-- signals:{key}:begin[^>]*-->\n).*?(\n<!-- signals:{key}:end -->)", flags=re.DOTALL
        )
        if not pattern.search(text):
            raise SystemExit(f"{PAGE}: no <!-- signals:{key}:begin --> ... end markers")
        text = pattern.sub(lambda m, t=make(): m.group(1) + t + m.group(2), text)
    return text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="only compare; exit 1 if the page is out of date")
    args = ap.parse_args(argv)
    old = PAGE.read_text(encoding="utf-8")
    new = render(old)
    if args.check:
        if new != old:
            print(f"{PAGE} is out of date: run python tools/signal_tables.py", file=sys.stderr)
            return 1
        return 0
    PAGE.write_text(new, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
