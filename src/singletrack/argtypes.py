"""argparse number types and the options every car-building command shares.

Ground floor of the command line: every ``*commands`` module imports from here, never from
``cli``, so the imports point one way (``cli`` -> commands modules -> this).
"""

from __future__ import annotations

import argparse


def positive_float(text: str) -> float:
    """argparse type: a number > 0."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not v > 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be positive")
    return v


def non_negative_float(text: str) -> float:
    """argparse type: a finite number >= 0."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0 <= v < float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number >= 0")
    return v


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
