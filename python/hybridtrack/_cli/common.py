"""Argument parsing shared by the subcommands."""

from __future__ import annotations

import argparse


def frame_range(text: str) -> tuple[int, int | None]:
    """``A:B`` (B exclusive; either may be left out) -> ``(A, B or None)``."""
    if ":" not in text:
        raise argparse.ArgumentTypeError(f"expected A:B (for example 0:100), got {text!r}")
    a, b = text.split(":", 1)
    try:
        start = int(a) if a.strip() else 0
        stop = int(b) if b.strip() else None
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected whole numbers in A:B, got {text!r}") from None
    if start < 0 or (stop is not None and stop <= start):
        raise argparse.ArgumentTypeError(f"the range {text!r} is empty or negative")
    return start, stop


def positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a number >= 1, got {v}")
    return v


def non_negative_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {v}")
    return v
