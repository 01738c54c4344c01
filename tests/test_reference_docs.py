"""The reference page's signal tables are generated from singletrack.signals and must match it."""

from pathlib import Path

import pytest

from script_helpers import load_script
from singletrack.signals import INPUT_NAMES, OUTPUT_NAMES

ROOT = Path(__file__).resolve().parents[1]


def _tool():
    return load_script("tools/signal_tables.py")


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


def _figures_tool():
    return load_script("tools/doc_figures.py")


def test_the_counted_figures_of_the_docs_match_the_code():
    """The figures a registry or ``derive`` gives (not the test1 CSV ones: .ci/checks runs test1
    for those)."""
    from singletrack.validation.checks import ALL_CHECKS

    tool = _figures_tool()
    expected = {"validation_checks": str(len(ALL_CHECKS)), "inputs": str(len(INPUT_NAMES))}
    expected["outputs"] = str(len(OUTPUT_NAMES))
    expected["vehicle_table"] = tool.FIGURES["vehicle_table"]()  # what singletrack vehicle derives
    seen = set()
    for path in tool.pages():
        for m in tool.MARK.finditer(path.read_text(encoding="utf-8")):
            assert m.group("name") in tool.FIGURES, f"{path}: unknown figure {m.group('name')}"
            if m.group("name") in expected:
                assert m.group("value") == expected[m.group("name")], f"{path}: run python tools/doc_figures.py"
                seen.add(m.group("name"))
    assert seen == set(expected)


def test_the_figure_tool_rewrites_only_between_its_markers():
    tool = _figures_tool()
    text = "Ten checks; <!-- fig:validation_checks -->10<!-- /fig --> checks, <!-- fig:outputs -->x<!-- /fig -->."
    out = tool.rewrite(text, "x.md")
    assert out.startswith("Ten checks; <!-- fig:validation_checks -->")
    assert f"<!-- fig:outputs -->{len(OUTPUT_NAMES)}<!-- /fig -->." in out
    assert "-->10<" not in out
    with pytest.raises(SystemExit, match="unknown figure 'nope'"):
        tool.rewrite("<!-- fig:nope -->1<!-- /fig -->", "x.md")
