"""Packaging facts: the version is written once, py.typed ships, the licence file exists."""

import tomllib
from pathlib import Path

import singletrack

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))


def test_version_is_written_once():
    project = PYPROJECT["project"]
    assert "version" not in project and "version" in project["dynamic"]
    assert PYPROJECT["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "singletrack.__version__"}
    assert singletrack.__version__.count(".") == 2


def test_py_typed_and_data_ship():
    assert (ROOT / "src" / "singletrack" / "py.typed").is_file()
    data = PYPROJECT["tool"]["setuptools"]["package-data"]["singletrack"]
    assert "py.typed" in data


def test_the_declared_licence_has_its_file():
    assert PYPROJECT["project"]["license"] == {"text": "MIT"}
    assert (ROOT / "LICENSE").read_text(encoding="utf-8").startswith("MIT License")


def test_slow_marker_is_declared():
    assert any(m.startswith("slow:") for m in PYPROJECT["tool"]["pytest"]["ini_options"]["markers"])
