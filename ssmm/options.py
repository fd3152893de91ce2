"""argparse types the commands share: a bad value is argparse's one-line error naming
the option (ssmm/cli.py ``Parser``), before any work."""
from __future__ import annotations

import argparse


def seed(text: str) -> int:
    """A random seed: a whole number >= 0 (NumPy's generators take no negative seed)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {value}")
    return value


def count(text: str) -> int:
    """A count of things (replicates, workers, samples): a whole number >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {value}")
    return value
