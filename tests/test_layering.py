"""The import rules and the things written once, read from the sources' syntax trees (ast):
every import counts, also one inside a function."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "singletrack"


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def imported_modules(name: str) -> set[str]:
    """The singletrack modules ``name`` imports anywhere in its source (absolute names)."""
    path = MODULES[name]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for a in node.names:
                sub = f"{target}.{a.name}"
                found.add(sub if sub in MODULES else target)
    return {m for m in found if m in MODULES and m != name}


def functions_named(fname: str) -> list[str]:
    """Where a function or method ``fname`` is defined: 'module:line' for each."""
    return [
        f"{name}:{node.lineno}"
        for name, path in MODULES.items()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
        if isinstance(node, ast.FunctionDef) and node.name == fname
    ]


def test_the_walker_sees_relative_and_lazy_imports():
    assert "singletrack.models.road" in imported_modules("singletrack.simulation")  # lazy, inside a function
    assert "singletrack.params" in imported_modules("singletrack.vehicle")
    assert "singletrack.params" in imported_modules("singletrack.gym.kernel")  # ..params


@pytest.mark.parametrize("name", ["singletrack.params", "singletrack.tyre_data", "singletrack.derived"])
def test_schema_and_packing_import_no_step(name):
    steps = {"singletrack.vehicle", "singletrack.model", "singletrack.simulation"}
    assert not imported_modules(name) & steps


def test_argtypes_imports_nothing_from_realtime():
    assert not {m for m in imported_modules("singletrack.argtypes") if m.split(".")[:2] == ["singletrack", "realtime"]}


def test_gym_imports_nothing_from_drive():
    for name in (m for m in MODULES if m.startswith("singletrack.gym")):
        assert not {m for m in imported_modules(name) if m.split(".")[:2] == ["singletrack", "drive"]}, name


def test_no_import_circle():
    graph = {name: imported_modules(name) for name in MODULES}
    state: dict[str, int] = {}  # 1 on the current path, 2 done

    def visit(name: str, path: list[str]) -> None:
        state[name] = 1
        for nxt in sorted(graph[name]):
            if state.get(nxt) == 1:
                circle = path[path.index(nxt) :] + [name, nxt] if nxt in path else [name, nxt]
                raise AssertionError("import circle: " + " -> ".join(circle))
            if nxt not in state:
                visit(nxt, path + [name])
        state[name] = 2

    for name in graph:
        if name not in state:
            visit(name, [])


def test_understeer_gradient_is_written_once():
    # validation.theory restates the physics on purpose (the independent reference)
    where = [w for w in functions_named("understeer_gradient") if not w.startswith("singletrack.validation.theory:")]
    assert [w.split(":")[0] for w in where] == ["singletrack.derived"]


def test_the_polyline_projection_is_written_once():
    for fname in ("segment_projection", "project_global", "project_local"):
        assert [w.split(":")[0] for w in functions_named(fname)] == ["singletrack.tracks"], fname
    assert "singletrack.tracks" in imported_modules("singletrack.path_driver")
    assert "segment_projection" in MODULES["singletrack.path_driver"].read_text(encoding="utf-8")


def test_the_gear_ratio_index_is_written_once():
    sums = [
        f"{name}:{node.lineno}"
        for name, path in MODULES.items()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
        if isinstance(node, ast.BinOp) and isinstance(node.left, ast.Attribute) and node.left.attr == "RATIO_R"
    ]
    assert [w.split(":")[0] for w in sums] == ["singletrack.params"]
    assert [w.split(":")[0] for w in functions_named("gear_ratio")] == ["singletrack.params"]


def test_the_old_tracks_module_name_still_imports_the_same_objects():
    import singletrack.drive.tracks as old
    import singletrack.tracks as new

    for name in ("Track", "Projection", "TrackError", "LapTimer", "ConeCounter", "load_track", "track_from_dict"):
        assert getattr(old, name) is getattr(new, name)
