"""The checks of a user's input, field by field: one home for the rules and their messages.

A ``Fields`` is bound to one input (its file, or another source such as ``model`` for
overrides) and to the caller's ``InputError`` subclass.  Each check returns the value
(as a float, int, bool, str or dict) or raises that class with one line
``<source>: <field>: <message>``, where the field is a path such as ``parameters.m1``,
``control[0].kp`` or ``effects.payload.mass``.  It lives in derive/ (the lowest layer)
so that the model file, the effects, the scenarios, the NMPC tasks, the model overrides,
the topic maps and the command-line options all check their fields the same way.
"""
from __future__ import annotations

import difflib
import math
from typing import NoReturn

from .errors import InputError


def join(field: str, key) -> str:
    """The path of ``key`` inside the table at ``field`` ("" for the top level)."""
    return f"{field}.{key}" if field else str(key)


def did_you_mean(name, candidates, cutoff: float = 0.6) -> str:
    """' (did you mean 'x'?)' for the closest of candidates to name, or ''."""
    near = difflib.get_close_matches(name, [str(c) for c in candidates], n=1, cutoff=cutoff) \
        if isinstance(name, str) else []
    return f" (did you mean {near[0]!r}?)" if near else ""


def _listing(names) -> str:
    return ", ".join(sorted(names) if isinstance(names, (set, frozenset)) else names)


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


class Fields:
    """Field checks of one input; every failure raises ``error`` naming the field."""

    def __init__(self, error: type[InputError] = InputError, source=None):
        self.error, self.source = error, source

    def fail(self, field: str, message: str) -> NoReturn:
        prefix = f"{self.source}: " if self.source is not None else ""
        raise self.error(f"{prefix}{field}: {message}")

    # --- tables and keys -------------------------------------------------------------
    def known(self, field: str, name, names, *, what: str = "key", label: str = "allowed"):
        """name, when it is one of names; else 'unknown <what> (did you mean ...?) (<label>: ...)'."""
        if name in names:
            return name
        self.fail(field, f"unknown {what}{did_you_mean(name, names)} ({label}: {_listing(names)})")

    def table(self, field: str, value, allowed=None, required=(), *, what: str = "key",
              expected: str = "expected a table") -> dict:
        """value, a table (dict) whose keys are among ``allowed`` (None: any) and include
        ``required``; a key's field is ``<field>.<key>``."""
        if not isinstance(value, dict):
            self.fail(field, expected)
        if allowed is not None:
            for k in value:
                self.known(join(field, k), k, allowed, what=what)
        for k in sorted(required):
            if k not in value:
                self.fail(join(field, k), f"missing {what}")
        return value

    # --- scalars ---------------------------------------------------------------------
    def number(self, field: str, value, *, lo: float | None = None, hi: float | None = None,
               positive: bool = False, unit: str = "", bounds: str | None = None) -> float:
        """A finite number (not true/false) as a float, > 0 with ``positive``, within
        [lo, hi] where given (``bounds`` names that range in the message, e.g. 'the
        physical bounds'); ``unit`` is said in the messages."""
        u = f" {unit}" if unit else ""
        if not _is_number(value):
            self.fail(field, f"expected a number{f' [{unit}]' if unit else ''}, got {value!r}")
        try:
            x = float(value)
        except OverflowError:                  # an integer beyond every float
            x = math.inf
        if not math.isfinite(x):
            self.fail(field, f"must be finite, got {value!r}")
        if positive and not x > 0:
            self.fail(field, f"must be positive, got {x:g}")
        if (lo is not None and x < lo) or (hi is not None and x > hi):
            if bounds is not None:
                self.fail(field, f"{x:g}{u} is outside {bounds} [{lo:g}, {hi:g}]{u}")
            self.fail(field, f"must be {_range(lo, hi)}{u}, got {x:g}")
        return x

    def integer(self, field: str, value, *, lo: int | None = None, hi: int | None = None) -> int:
        """A whole number (not true/false, not 2.0) within [lo, hi] where given."""
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(field, f"expected an integer, got {value!r}")
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            self.fail(field, f"must be an integer {_range(lo, hi)}, got {value!r}")
        return value

    def boolean(self, field: str, value) -> bool:
        if not isinstance(value, bool):
            self.fail(field, f"expected true or false, got {value!r}")
        return value

    def string(self, field: str, value) -> str:
        if not isinstance(value, str):
            self.fail(field, f"expected a string, got {value!r}")
        return value

    def choice(self, field: str, value, choices) -> str:
        """One of the strings ``choices``."""
        if not isinstance(value, str) or value not in choices:
            self.fail(field, f"must be one of {_listing(choices)}, got {value!r}")
        return value

    def numbers(self, field: str, value, n: int | None = None, **number) -> tuple:
        """A list of numbers (``n`` of them where given), each checked as ``number``;
        element i's field is ``<field>[i]``."""
        if not isinstance(value, list) or (n is not None and len(value) != n) or (n is None and not value):
            what = f"a list of {n} numbers" if n is not None else "a non-empty list of numbers"
            self.fail(field, f"expected {what}, got {value!r}")
        return tuple(self.number(f"{field}[{i}]", x, **number) for i, x in enumerate(value))


def _range(lo, hi) -> str:
    if lo is not None and hi is not None:
        return f"in [{lo:g}, {hi:g}]"
    return f">= {lo:g}" if lo is not None else f"<= {hi:g}"
