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


def team_sizes(text: str) -> tuple[int, ...]:
    """An argparse type: ``2,3,4`` or ``2-8`` or a mix (``2,4-6``) -> sorted distinct team sizes.

    Example:
        >>> team_sizes("2,4-6")
        (2, 4, 5, 6)
    """
    sizes: set[int] = set()
    try:
        for part in text.split(","):
            low, _, high = part.strip().partition("-")
            sizes.update(range(int(low), int(high or low) + 1))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected team sizes like 2,3,4 or 2-8, got {text!r}") from None
    if not sizes or min(sizes) < 2 or max(sizes) > 64:
        raise argparse.ArgumentTypeError(f"team sizes must lie in [2, 64], got {text!r}")
    return tuple(sorted(sizes))


def target_speeds(text: str) -> tuple[float, ...]:
    """An argparse type: ``0.4`` or ``0.2,0.4,0.6`` -> the distinct escape speeds, in order given.

    Example:
        >>> target_speeds("0.2,0.4,0.2")
        (0.2, 0.4)
    """
    try:
        speeds = tuple(dict.fromkeys(float(part) for part in text.split(",")))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected speeds like 0.4 or 0.2,0.4,0.6, got {text!r}") from None
    if not all(0.0 <= v <= 10.0 for v in speeds):
        raise argparse.ArgumentTypeError(f"target speeds must lie in [0, 10] m/s, got {text!r}")
    return speeds


def setting(text: str) -> tuple[str, bool | int | float | str]:
    """An argparse type: ``KEY=VALUE`` with a number, ``true`` / ``false`` or a word (a choice such as
    ``slot_rule=bisector``) -> ``(KEY, value)``. The settings' own checks then name a value of the wrong
    kind.

    Example:
        >>> setting("approach_rate=8"), setting("herd=false"), setting("slot_rule=bisector")
        (('approach_rate', 8), ('herd', False), ('slot_rule', 'bisector'))
    """
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    raw = raw.strip()
    if raw.lower() in ("true", "false"):
        return key.strip(), raw.lower() == "true"
    for kind in (int, float):
        try:
            return key.strip(), kind(raw)
        except ValueError:
            pass
    if raw.isidentifier():
        return key.strip(), raw
    raise argparse.ArgumentTypeError(f"expected a number, true, false or a word after {key.strip()}=, got {raw!r}")
