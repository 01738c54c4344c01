"""PAC2002 tyre data: ``.tir`` property files and the vehicle file's ``[tyre_model]`` tables.

A vehicle file names its tyre and may add to or override the file's coefficients
(``docs/tyres.md``)::

    [tyre_model]
    tyre_file = "sedan_pac02.tir"   # relative to the vehicle file, or a built-in name
    rbx1 = 13.276                   # PAC2002 names in lower case: both axles
    [tyre_model.front]
    lky = 0.79                      # this axle only

Precedence: the .tir file, then ``[tyre_model]``, then ``[tyre_model.front]`` /
``[tyre_model.rear]``. Scaling factors (L*) absent everywhere are 1 (the MF-Tyre
convention); QBZ10, SSZ1 and SSZ2 absent are 0; FZMAX absent is no load limit; the aligning-torque coefficients (QBZ*,
QCZ1, QDZ*, QEZ*, QHZ*) come as a group or not at all (then M_z = 0); every other
coefficient ``physics.pac2002.TC`` lists must be given. ``tyre_arrays`` packs a model
into the flat float64 arrays the compiled functions read.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ParameterError
from .files import builtin_names, builtin_text
from .physics.pac2002 import NAMES, TC

#: Sections of a .tir file whose entries are read; others are ignored.
TIR_SECTIONS = (
    "UNITS",
    "MODEL",
    "DIMENSION",
    "VERTICAL",
    "VERTICAL_FORCE_RANGE",
    "SCALING_COEFFICIENTS",
    "LONGITUDINAL_COEFFICIENTS",
    "LATERAL_COEFFICIENTS",
    "ALIGNING_COEFFICIENTS",
)
FORMATS = ("PAC2002", "MF_05")
SI_UNITS = {"LENGTH": ("meter", "m"), "FORCE": ("newton", "n"), "ANGLE": ("radian", "rad")}
SCALING = tuple(n for n in NAMES if n.startswith("L"))
ZERO_IF_ABSENT = ("QBZ10", "SSZ1", "SSZ2")
INF_IF_ABSENT = ("FZMAX",)
ALIGNING = tuple(n for n in NAMES if n[0] == "Q" and n not in ZERO_IF_ABSENT)
REQUIRED = tuple(n for n in NAMES if n not in SCALING + ZERO_IF_ABSENT + INF_IF_ABSENT and n not in ALIGNING)
POSITIVE = ("UNLOADED_RADIUS", "FNOMIN", "LFZO", "PCX1", "PCY1", "PKY2", "PTY2", "FZMAX")

#: Combined-slip coefficients of the reference tyre (not in its .tir; see the file's header).
REFERENCE_TYRE = "sedan_pac02"
REFERENCE_COMBINED = {
    "RBX1": 13.276,
    "RBX2": -13.778,
    "RCX1": 1.2568,
    "REX1": 0.65225,
    "REX2": -0.24948,
    "RHX1": 0.0050722,
    "RBY1": 7.1433,
    "RBY2": 9.1916,
    "RBY3": -0.027856,
    "RCY1": 1.0719,
    "REY1": -0.27572,
    "REY2": 0.32802,
    "RHY1": 5.7448e-06,
    "RHY2": -3.1368e-05,
    "RVY1": -0.027825,
    "RVY2": 0.053604,
    "RVY4": 12.12,
    "RVY5": 1.9,
    "RVY6": -10.704,
}

_LINE = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)\s*=\s*(.*)$")


@dataclass
class TyreModel:
    """Complete PAC2002 coefficients of both axles (every name of ``TC``)."""

    source: str  # where the data came from, for messages and ``singletrack vehicle``
    front: dict[str, float]
    rear: dict[str, float]

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        return coefficient_array(self.front), coefficient_array(self.rear)


def builtin_tyre_names() -> list[str]:
    return builtin_names("tyres", ".tir")


def _builtin_text(name: str) -> str:
    return builtin_text("tyres", name, ".tir")


def _value(raw: str) -> str | float:
    raw = raw.split("$", 1)[0].strip()
    if len(raw) >= 2 and raw[0] == raw[-1] and raw[0] in "'\"":
        return raw[1:-1]
    try:
        return float(raw)
    except ValueError:
        return raw  # kept as text; an error if the formulas need it


def parse_tir(text: str) -> dict[str, str | float]:
    """Entries of the known sections of a .tir text, names in upper case."""
    out: dict[str, str | float] = {}
    section = ""
    for line in text.splitlines():
        s = line.strip()
        if not s or s[0] in "$!{":
            continue
        if s.startswith("["):
            section = s[1 : s.find("]")].strip().upper() if "]" in s else ""
            continue
        m = _LINE.match(s)
        if m and section in TIR_SECTIONS:
            out[m.group(1).upper()] = _value(m.group(2))
    return out


def read_tir(name_or_path: str | Path, base_dir: Path | None = None) -> tuple[dict[str, str | float], str]:
    """Entries of a .tir file and a label for messages: a path (relative to ``base_dir``
    when given) or the name of a built-in tyre (with or without ``.tir``)."""
    text_name = str(name_or_path)
    path = Path(text_name)
    if base_dir is not None and not path.is_absolute():
        path = base_dir / path
    if path.is_file():
        return parse_tir(path.read_text(encoding="utf-8", errors="replace")), str(path)
    stem = text_name[:-4] if text_name.endswith(".tir") else text_name
    if stem in builtin_tyre_names():
        return parse_tir(_builtin_text(stem)), f"<built-in tyre {stem}>"
    raise ParameterError(
        [
            f"tyre_model.tyre_file = {text_name!r}: no such file ({path}) and not a built-in tyre "
            f"({', '.join(builtin_tyre_names())})"
        ]
    )


def _check_header(entries: dict[str, Any], label: str, problems: list[str]) -> None:
    fmt = entries.get("PROPERTY_FILE_FORMAT")
    if fmt is not None and str(fmt).upper() not in FORMATS:
        problems.append(f"{label}: PROPERTY_FILE_FORMAT = {fmt!r}: allowed {', '.join(FORMATS)}")
    for key, allowed in SI_UNITS.items():
        unit = entries.get(key)
        if unit is not None and str(unit).lower() not in allowed:
            problems.append(f"{label}: [UNITS] {key} = {unit!r}: only SI is read ({allowed[0]})")


def complete_coefficients(
    layers: list[tuple[str, dict[str, Any]]], problems: list[str]
) -> tuple[dict[str, float] | None, list[str]]:
    """Merge coefficient layers (later ones win; names any case) into a complete set of
    ``TC`` names. Bad values go to ``problems`` (one line each); returns the set (None on
    any problem) and the names missing."""
    merged: dict[str, tuple[Any, str]] = {}
    for label, layer in layers:
        for k, v in layer.items():
            merged[k.upper()] = (v, label)
    n_before = len(problems)
    out: dict[str, float] = {}
    for name in NAMES:
        if name not in merged:
            continue
        v, label = merged[name]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            problems.append(f"{label}: {name} = {v!r}: must be a finite number")
        elif name in POSITIVE and not v > 0:
            problems.append(f"{label}: {name} = {v!r}: must be positive")
        else:
            out[name] = float(v)
    if any(n in merged for n in ALIGNING):
        missing = [n for n in REQUIRED + ALIGNING if n not in merged]
    else:
        missing = [n for n in REQUIRED if n not in merged]
    if "PKY1" in out and not out["PKY1"] < 0:
        problems.append(
            f"{merged['PKY1'][1]}: PKY1 = {out['PKY1']!r}: must be negative (ISO/ADAMS sign: "
            "a positive slip angle gives a negative side force)"
        )
    if len(problems) > n_before or missing:
        return None, missing
    for name in NAMES:
        if name not in out:
            out[name] = 1.0 if name in SCALING else math.inf if name in INF_IF_ABSENT else 0.0
    return out, missing


def _missing_line(what: str, sources: str, missing: list[str]) -> str:
    return (
        f"{what}: missing PAC2002 coefficient{'s' if len(missing) > 1 else ''} {', '.join(missing)} "
        f"(in {sources}; add to the .tir or, in lower case, to [tyre_model])"
    )


def coefficient_array(coefficients: dict[str, float]) -> np.ndarray:
    """A complete coefficient set as the float64 array of ``TC`` order."""
    c = np.zeros(TC.N, dtype=np.float64)
    for name in NAMES:
        c[TC[name]] = coefficients[name]
    return c


def tyre_model_from_table(table: dict[str, Any], label: str, base_dir: Path | None = None) -> TyreModel:
    """The vehicle file's ``[tyre_model]`` table (with its ``front``/``rear`` sub-tables)."""
    problems: list[str] = []
    layers: list[tuple[str, dict[str, Any]]] = []
    source = label
    file_name = table.get("tyre_file")
    if file_name is not None:
        if not isinstance(file_name, str):
            raise ParameterError([f"{label}: tyre_model.tyre_file = {file_name!r}: must be a string"])
        try:
            entries, source = read_tir(file_name, base_dir)
        except ParameterError as exc:
            raise ParameterError([f"{label}: {q}" for q in exc.problems]) from None
        _check_header(entries, source, problems)
        layers.append((source, {k: v for k, v in entries.items() if k in NAMES}))
    common: dict[str, Any] = {}
    for key, val in table.items():
        if key in ("tyre_file", "front", "rear"):
            continue
        if key.upper() not in NAMES:
            problems.append(_unknown(label, f"tyre_model.{key}", key))
        else:
            common[key] = val
    layers.append((f"{label} [tyre_model]", common))
    axles, missing = [], []
    for axle in ("front", "rear"):
        sub = table.get(axle, {})
        if not isinstance(sub, dict):
            problems.append(f"{label}: tyre_model.{axle} = {sub!r}: must be a table")
            sub = {}
        for key in sub:
            if key.upper() not in NAMES:
                problems.append(_unknown(label, f"tyre_model.{axle}.{key}", key))
        sub = {k: v for k, v in sub.items() if k.upper() in NAMES}
        coefficients, miss = complete_coefficients(layers + [(f"{label} [tyre_model.{axle}]", sub)], problems)
        axles.append(coefficients)
        missing.append(miss)
    sources = " + ".join(lab for lab, _ in layers)
    if missing[0] and missing[0] == missing[1]:
        problems.append(_missing_line(f"{label} (both axles)", sources, missing[0]))
    else:
        for axle, miss in zip(("front", "rear"), missing, strict=True):
            if miss:
                problems.append(_missing_line(f"{label} ({axle} tyre)", f"{sources} + [tyre_model.{axle}]", miss))
    if problems:
        raise ParameterError(list(dict.fromkeys(problems)))
    assert axles[0] is not None and axles[1] is not None
    return TyreModel(source, axles[0], axles[1])


def _unknown(label: str, path: str, key: str) -> str:
    hint = " (PAC2002 names in lower case)" if key.upper() == key else ""
    return f"{label}: unknown key {path}: not a PAC2002 coefficient the model reads{hint}"


def reference_tyre_model(lky_front: float = 1.0, lky_rear: float = 1.0) -> TyreModel:
    """The built-in reference tyre with its combined-slip coefficients, per-axle LKY."""
    entries = {k: v for k, v in parse_tir(_builtin_text(REFERENCE_TYRE)).items() if k in NAMES}
    problems: list[str] = []
    label = f"<built-in tyre {REFERENCE_TYRE}>"
    base: list[tuple[str, dict[str, Any]]] = [
        (label, entries),
        ("reference combined-slip coefficients", REFERENCE_COMBINED),
    ]
    front, _ = complete_coefficients(base + [("rule", {"LKY": lky_front})], problems)
    rear, _ = complete_coefficients(base + [("rule", {"LKY": lky_rear})], problems)
    if problems or front is None or rear is None:  # pragma: no cover - the shipped data is complete
        raise ParameterError(problems)
    return TyreModel(label, front, rear)


def axle_cornering_stiffness(coefficients: dict[str, float], fz_axle: float) -> float:
    """dF_y/dalpha of an axle at zero slip [N/rad], evaluated without compiling."""
    from .physics.pac2002 import axle_slip_stiffness

    f = getattr(axle_slip_stiffness, "py_func", axle_slip_stiffness)
    return float(f(fz_axle, coefficient_array(coefficients), 0)[1])


def lky_for_stiffness(coefficients: dict[str, float], fz_axle: float, target_npr: float) -> float:
    """LKY that gives the axle the cornering stiffness ``target_npr`` at ``fz_axle``.

    The slope at the shifted zero is B C D to within (B S_H)^2, so a few fixed-point
    steps on LKY converge to machine precision."""
    c = dict(coefficients)
    lky = c["LKY"]
    for _ in range(6):
        c["LKY"] = lky
        lky *= target_npr / axle_cornering_stiffness(c, fz_axle)
    return lky


def legacy_tyre_model(values: dict[str, Any]) -> TyreModel:
    """Tyres of a vehicle file without ``[tyre_model]`` (schema 1): the reference tyre, with
    each axle's LKY set so its cornering stiffness at the static load equals the file's
    Magic Formula B C F_z,static (its stiffness on a road of friction 1)."""
    m, g = values["body.mass_kg"], values["environment.gravity_mps2"]
    wb, a = values["body.wheelbase_m"], values["body.cg_to_front_axle_m"]
    fz1, fz2 = m * g * (wb - a) / wb, m * g * a / wb
    base = reference_tyre_model()
    lf = lky_for_stiffness(base.front, fz1, values["tyre_front.b_per_rad"] * values["tyre_front.c_shape"] * fz1)
    lr = lky_for_stiffness(base.rear, fz2, values["tyre_rear.b_per_rad"] * values["tyre_rear.c_shape"] * fz2)
    model = reference_tyre_model(lf, lr)
    model.source += " (no [tyre_model] in the vehicle file: LKY from its B C F_z)"
    return model


def tyre_arrays(model: TyreModel | Any) -> tuple[np.ndarray, np.ndarray]:
    """(front, rear) coefficient arrays in ``TC`` order of a ``TyreModel`` or a ``Vehicle``."""
    tm = getattr(model, "tyre_model", model)
    return tm.arrays()


def tyre_model_toml(model: TyreModel) -> dict[str, Any]:
    """A self-contained ``[tyre_model]`` table (no file reference) for the same tyres."""
    return {
        "front": {k.lower(): v for k, v in model.front.items()},
        "rear": {k.lower(): v for k, v in model.rear.items()},
    }
