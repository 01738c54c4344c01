"""argparse number types and the options every car-building command shares.

Ground floor of the command line: every ``*commands`` module imports from here, never from
``cli``, so the imports point one way (``cli`` -> commands modules -> this).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import TypeVar

from .addresses import AddressError, parse_address

N = TypeVar("N", int, float)


def _parse(text: str, convert: Callable[[str], N], what: str) -> N:
    """``text`` read by ``convert`` (``int`` or ``float``); argparse's one-line error naming
    what was wanted else."""
    try:
        return convert(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None


def positive_float(text: str) -> float:
    """argparse type: a number > 0."""
    v = _parse(text, float, "a number")
    if not v > 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be positive")
    return v


def non_negative_float(text: str) -> float:
    """argparse type: a finite number >= 0."""
    v = _parse(text, float, "a number")
    if not 0 <= v < float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number >= 0")
    return v


def run_duration(text: str) -> float:
    """argparse type: ``run --duration``, within a scenario file's ``duration_s`` range
    (0 ... 1e6 s), so that the step count is a finite number; a run whose table would not fit
    in memory is refused later with the size it would need (docs/robustness.md)."""
    from .scenario import MAX_DURATION_S

    v = _parse(text, float, "a number")
    if not 0 <= v <= MAX_DURATION_S:
        raise argparse.ArgumentTypeError(
            f"{text!r}: allowed 0 ... {MAX_DURATION_S:g} s (the range of a scenario's duration_s)"
        )
    return v


def worker_count(text: str) -> int:
    """argparse type: a number of worker processes, a whole number 1-4096."""
    n = _parse(text, int, "a whole number")
    if not 1 <= n <= 4096:
        raise argparse.ArgumentTypeError(f"{text!r}: allowed 1 ... 4096")
    return n


def port_number(text: str) -> int:
    """argparse type: a TCP/UDP port 0-65535 (0: any free port)."""
    v = _parse(text, int, "a port number")
    if not 0 <= v <= 65535:
        raise argparse.ArgumentTypeError(f"port {v} outside 0-65535")
    return v


def address(text: str) -> tuple[str, int]:
    """argparse type: HOST:PORT (or PORT, on 127.0.0.1)."""
    try:
        return parse_address(text)
    except AddressError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_address_option(parser: argparse.ArgumentParser, flag: str, help: str, **kwargs) -> None:
    """An option that takes HOST:PORT (:func:`address`), shown as ``HOST:PORT`` in the help."""
    parser.add_argument(flag, type=address, metavar="HOST:PORT", help=help, **kwargs)


def add_model_options(parser: argparse.ArgumentParser, dt: bool = True) -> None:
    """--vehicle, --variant (and --dt): shared by every command that builds a car."""
    parser.add_argument("--vehicle", help="built-in vehicle name or path to a vehicle TOML file")
    parser.add_argument("--variant", choices=("default", "thesis"), help="model variant (default: default)")
    if dt:
        parser.add_argument(
            "--dt",
            type=positive_float,
            help="fixed step in seconds; overrides a scenario's dt_s (default: its dt_s, else 0.001)",
        )
