"""Shared by the tests that need an optional extra or a program. CI installs every one of them,
so a missing one is a broken install: the test fails and says what to install (never a skip,
which would hide it)."""

from __future__ import annotations

import importlib
import shutil
from types import ModuleType

import pytest


def need(module: str, extra: str) -> ModuleType:
    """``module``, imported; else the test fails naming the extra that brings it and how to install it."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        pytest.fail(
            f"{module} cannot be imported ({exc}): it comes with the '{extra}' extra, "
            f"pip install -e '.[{extra}]' (CI installs it)",
            pytrace=False,
        )


def need_chromium() -> str:
    """The chromium executable the browser tests drive; else the test fails saying how to install it."""
    path = shutil.which("chromium") or shutil.which("chromium-browser")
    if path is None:
        pytest.fail(
            "no chromium executable on PATH: the browser tests use Debian's chromium "
            "(apt-get install chromium; .ci/run installs it)",
            pytrace=False,
        )
    return path
