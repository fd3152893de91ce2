"""argparse types the commands share: a bad value is argparse's one-line error naming
the option (ssmm/cli.py ``Parser``), before any work."""
from __future__ import annotations

import argparse


def _whole(text: str, least: int) -> int:
    """A whole number >= least, else argparse's error."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= {least}, got {text!r}") from None
    if value < least:
        raise argparse.ArgumentTypeError(f"expected a whole number >= {least}, got {value}")
    return value


def seed(text: str) -> int:
    """A random seed: a whole number >= 0 (NumPy's generators take no negative seed)."""
    return _whole(text, 0)


def count(text: str) -> int:
    """A count of things (replicates, workers, samples): a whole number >= 1."""
    return _whole(text, 1)
