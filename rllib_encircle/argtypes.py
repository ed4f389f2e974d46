"""Argparse value types shared by the ``encircle`` subcommands."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any


def bounded(kind: Callable[[str], Any], low: float, high: float) -> Callable[[str], Any]:
    """An argparse ``type`` that parses with ``kind`` and requires ``low <= value <= high``.

    Example:
        >>> bounded(int, 2, 8)("3")
        3
    """

    def parse(text: str) -> Any:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {getattr(kind, '__name__', kind)}, got {text!r}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{value} is out of range [{low}, {high}]")
        return value

    return parse
