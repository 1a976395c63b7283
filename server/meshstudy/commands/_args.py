"""Argument types shared by several subcommands (argparse turns their errors into one line, exit 2)."""

from __future__ import annotations

import argparse

MIN_RESAMPLES = 100


def resamples(text: str) -> int:
    """``--resamples N``: bootstrap resamples of each confidence interval, at least :data:`MIN_RESAMPLES`."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number of bootstrap resamples, got {text!r}") from None
    if value < MIN_RESAMPLES:
        raise argparse.ArgumentTypeError(f"use at least {MIN_RESAMPLES} bootstrap resamples, got {value}")
    return value
