"""The reference page's signal tables are generated from singletrack.signals and must match it."""

import importlib.util
from pathlib import Path

from singletrack.signals import INPUT_NAMES, OUTPUT_NAMES

ROOT = Path(__file__).resolve().parents[1]


def _tool():
    spec = importlib.util.spec_from_file_location("signal_tables", ROOT / "tools" / "signal_tables.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_page_matches_the_signal_list():
    tool = _tool()
    page = tool.PAGE.read_text(encoding="utf-8")
    assert tool.render(page) == page, "docs/reference/inputs-outputs.md is stale: run python tools/signal_tables.py"


def test_every_signal_is_on_the_page_once():
    page = (ROOT / "docs" / "reference" / "inputs-outputs.md").read_text(encoding="utf-8")
    for name in INPUT_NAMES + OUTPUT_NAMES:
        assert page.count(f"| `{name}` |") == 1, name


def test_edge_units_follow_the_name_suffix():
    tool = _tool()
    assert tool.edge_unit("yaw_acc_dps2", "rad/s^2") == "deg/s²"
    assert tool.edge_unit("vx_mps", "m/s") == "m/s"
    assert tool.edge_unit("brake_force_n", "N") == "N"
    assert tool.edge_unit("gear", "1") == "–"


def test_the_typed_enums_match_the_signal_lists():
    from singletrack import _signal_enums, signals

    tool = _tool()
    assert tool.ENUMS.read_text(encoding="utf-8") == tool.enum_module(), "run python tools/signal_tables.py"
    for name in ("U", "Y", "S"):
        typed, runtime = getattr(_signal_enums, name), getattr(signals, name)
        assert [(m.name, int(m)) for m in typed] == [(m.name, int(m)) for m in runtime]
