"""The import rules and the things written once, read from the sources' syntax trees (ast):
every import counts, also one inside a function."""

from __future__ import annotations

import ast
import functools
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "singletrack"


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


@functools.cache
def syntax_tree(path: Path) -> ast.Module:
    """The parsed source of ``path``, once per test session (the tests only read the trees)."""
    return ast.parse(path.read_text(encoding="utf-8"))


@functools.cache
def all_nodes(path: Path) -> tuple[ast.AST, ...]:
    """Every node of ``path``'s syntax tree, as ``ast.walk`` yields them."""
    return tuple(ast.walk(syntax_tree(path)))


def imported_modules(name: str) -> set[str]:
    """The singletrack modules ``name`` imports anywhere in its source (absolute names)."""
    path = MODULES[name]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in all_nodes(path):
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
        for node in all_nodes(path)
        if isinstance(node, ast.FunctionDef) and node.name == fname
    ]


def test_the_walker_sees_relative_and_lazy_imports():
    assert "singletrack.models.road" in imported_modules("singletrack.simulation")  # lazy, inside a function
    assert "singletrack.models.wheels" in imported_modules("singletrack.vehicle")  # .models.wheels
    assert "singletrack.params" in imported_modules("singletrack.models.wheels")  # ..params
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


def _number(node: ast.AST, value: float) -> bool:
    return isinstance(node, ast.Constant) and type(node.value) in (int, float) and node.value == value


def _scaled_dot(node: ast.AST) -> bool:
    """(a*b + c*d) * k or / k: a point's offset along a segment, in units of the segment."""

    def dot(n: ast.AST) -> bool:
        return (
            isinstance(n, ast.BinOp)
            and isinstance(n.op, ast.Add)
            and all(isinstance(side, ast.BinOp) and isinstance(side.op, ast.Mult) for side in (n.left, n.right))
        )

    scaled = isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Mult, ast.Div))
    return scaled and (dot(node.left) or dot(node.right))


def projects_onto_a_segment(fn: ast.FunctionDef) -> bool:
    """Whether ``fn`` clamps a scaled dot product to [0, 1] (the parameter t of a point's
    projection onto a segment): by ``if t < 0 ... if t > 1`` or by a call with 0 or 1
    (min/max, clip) on it."""
    along = {
        t.id
        for n in ast.walk(fn)
        if isinstance(n, ast.Assign) and _scaled_dot(n.value)
        for t in n.targets
        if isinstance(t, ast.Name)
    }
    low: set[str] = set()
    high: set[str] = set()
    for n in ast.walk(fn):
        if isinstance(n, ast.Compare) and isinstance(n.left, ast.Name) and len(n.ops) == 1:
            if isinstance(n.ops[0], (ast.Lt, ast.LtE)) and _number(n.comparators[0], 0):
                low.add(n.left.id)
            if isinstance(n.ops[0], (ast.Gt, ast.GtE)) and _number(n.comparators[0], 1):
                high.add(n.left.id)
        if isinstance(n, ast.Call) and any(_number(a, 0) or _number(a, 1) for a in n.args):
            if any(_scaled_dot(a) or (isinstance(a, ast.Name) and a.id in along) for a in n.args):
                return True
    return bool(low & high & along)


def test_the_segment_projection_detector_sees_the_usual_ways_of_writing_it():
    written = [
        "def f(px, x0, dx, py, y0, dy, ll):\n    t = ((px - x0) * dx + (py - y0) * dy) / ll\n"
        "    if t < 0.0:\n        t = 0.0\n    elif t > 1.0:\n        t = 1.0\n    return t",
        "def f(rx, dx, ry, dy, inv):\n    return min(max((rx * dx + ry * dy) * inv, 0.0), 1.0)",
        "def f(rx, dx, ry, dy, ll):\n    t = (rx * dx + ry * dy) / ll\n    return np.clip(t, 0, 1)",
    ]
    for src in written:
        assert projects_onto_a_segment(ast.parse(src).body[0]), src
    assert not projects_onto_a_segment(ast.parse("def f(a, b):\n    return min(max(a * b, 0.0), 1.0)").body[0])


def test_the_polyline_projection_is_written_once():
    for fname in ("segment_projection", "nearest_segment", "project_global", "project_local"):
        assert [w.split(":")[0] for w in functions_named(fname)] == ["singletrack.tracks"], fname
    found = [
        f"{name}:{node.name}"
        for name, path in MODULES.items()
        for node in all_nodes(path)
        if isinstance(node, ast.FunctionDef) and projects_onto_a_segment(node)
    ]
    assert found == ["singletrack.tracks:segment_projection"]


def calls_in(name: str) -> set[str]:
    """The names of the functions and methods module ``name`` calls."""
    return {
        node.func.attr if isinstance(node.func, ast.Attribute) else node.func.id
        for node in all_nodes(MODULES[name])
        if isinstance(node, ast.Call) and isinstance(node.func, (ast.Attribute, ast.Name))
    }


def test_the_path_driver_and_the_drive_page_use_the_tracks_geometry():
    assert "singletrack.tracks" in imported_modules("singletrack.path_driver")
    assert "nearest_segment" in calls_in("singletrack.path_driver")
    assert "singletrack.tracks" in imported_modules("singletrack.drive.app")
    assert {"axle_ground", "tyre_heights", "start_tyre_heights"} <= calls_in("singletrack.drive.app")
    # nothing on the drive page's server side places points about the car itself
    for name in MODULES:
        if name.startswith("singletrack.drive."):
            assert not {"cos", "sin"} & calls_in(name), name


def test_the_gear_ratio_index_is_written_once():
    sums = [
        f"{name}:{node.lineno}"
        for name, path in MODULES.items()
        for node in all_nodes(path)
        if isinstance(node, ast.BinOp) and isinstance(node.left, ast.Attribute) and node.left.attr == "RATIO_R"
    ]
    assert [w.split(":")[0] for w in sums] == ["singletrack.params"]
    assert [w.split(":")[0] for w in functions_named("gear_ratio")] == ["singletrack.params"]


def test_the_old_tracks_module_name_still_imports_the_same_objects():
    import singletrack.drive.tracks as old
    import singletrack.tracks as new

    for name in ("Track", "Projection", "TrackError", "LapTimer", "ConeCounter", "load_track", "track_from_dict"):
        assert getattr(old, name) is getattr(new, name)


#: The arrays a phase reads by index (parameters, state, inputs, outputs, tables).
STEP_ARRAYS = {"p", "x", "x0", "xn", "u", "y", "src", "c", "tab"}


def positional_passing(name: str) -> list[str]:
    """Where module ``name`` unpacks more than three values positionally, or reads a tuple
    by a constant index (an array named in STEP_ARRAYS, or its shape, is not a tuple)."""
    found = []
    for node in all_nodes(MODULES[name]):
        targets = node.targets if isinstance(node, ast.Assign) else [node.target] if isinstance(node, ast.For) else []
        found += [
            f"{name}:{t.lineno} unpacks {len(t.elts)}" for t in targets if isinstance(t, ast.Tuple) and len(t.elts) > 3
        ]
        if (
            isinstance(node, ast.Subscript)
            and isinstance(node.slice, ast.Constant)
            and isinstance(node.slice.value, int)
        ):
            base = node.value
            array = isinstance(base, ast.Name) and base.id in STEP_ARRAYS
            shape = isinstance(base, ast.Attribute) and base.attr == "shape"
            if not (array or shape):
                found.append(f"{name}:{node.lineno} {ast.unparse(node)}")
    return found


def test_the_phases_pass_named_records():
    phases = [m for m in MODULES if m.startswith("singletrack.models")] + ["singletrack.vehicle"]
    assert len(phases) > 8
    assert [w for m in phases for w in positional_passing(m)] == []


def test_the_positional_check_sees_an_unpacking_and_an_index(tmp_path):
    source = "def f(q):\n    a, b, c, d = q\n    return q[2] + src[1] + c.shape[0]\n"
    path = tmp_path / "probe.py"
    path.write_text(source, encoding="utf-8")
    MODULES["probe"] = path
    try:
        assert positional_passing("probe") == ["probe:2 unpacks 4", "probe:3 q[2]"]
    finally:
        del MODULES["probe"]


def defines_code(name: str) -> bool:
    body = syntax_tree(MODULES[name]).body
    return any(isinstance(n, (ast.FunctionDef, ast.ClassDef, ast.Assign)) for n in body)


def test_the_compiled_step_is_in_the_cache_digest():
    # singletrack._jit keys a kernel's cache on the sources its module can reach through its
    # imports: every module the step is made of must be among them, or an edit to it would
    # run the old compiled step
    from singletrack._jit import import_closure

    step = {"singletrack.vehicle", "singletrack.records"} | {
        m for m in MODULES if m.startswith(("singletrack.models", "singletrack.physics")) and defines_code(m)
    }
    reached = {p.resolve() for p in import_closure(MODULES["singletrack.simulation"].resolve())}
    missing = [m for m in sorted(step) if MODULES[m].resolve() not in reached]
    assert missing == []


def test_the_kernels_door_hands_out_the_models_steps():
    from singletrack import vehicle
    from singletrack.models import report, wheels

    assert vehicle.evaluate is report.evaluate
    assert vehicle.evaluate_wheels is wheels.evaluate_wheels


def flag_reads(path: Path) -> list[str]:
    """Where a module reads a packed variant flag ``P.F_...`` (attribute access on ``P``)."""
    return [
        f"{path.name}:{node.lineno} P.{node.attr}"
        for node in all_nodes(path)
        if isinstance(node, ast.Attribute)
        and node.attr.startswith("F_")
        and isinstance(node.value, ast.Name)
        and node.value.id == "P"
    ]


def test_flag_reads_are_found(tmp_path):
    probe = tmp_path / "flag_probe.py"
    probe.write_text("def f(p):\n    return p[P.F_BANK] > 0.5\n", encoding="utf-8")
    assert flag_reads(probe) == ["flag_probe.py:2 P.F_BANK"]


def test_no_packed_flag_chooses_a_code_path_inside_a_model():
    """Each step is one model: what the report's model leaves out is a constant argument of
    its step (``report=True``), not a packed flag read in the phases."""
    reads = [r for path in sorted((PACKAGE / "models").glob("*.py")) for r in flag_reads(path)]
    assert reads == []
