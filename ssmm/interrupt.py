"""The signals a command stops on, raised as exceptions and remembered.

SIGINT raises KeyboardInterrupt, SIGTERM ``Terminated`` (so that transactions roll back);
both are also remembered, because a library that checks for Ctrl-C inside a long call
may swallow the exception and return early (CasADi's solvers do): a loop that calls such
a library calls ``check()`` once a round, which raises the signal's exception again.
"""
from __future__ import annotations

import signal

RECEIVED: list[str] = []        # names of the signals received since install()


class Terminated(BaseException):
    """SIGTERM, raised like KeyboardInterrupt so that transactions roll back."""


def _on_sigint(signum, frame):
    RECEIVED.append("SIGINT")
    raise KeyboardInterrupt


def _on_sigterm(signum, frame):
    RECEIVED.append("SIGTERM")
    raise Terminated()


def install() -> dict | None:
    """The handlers of this module (main thread only); returns the old ones (None: not the
    main thread, nothing installed)."""
    RECEIVED.clear()
    try:
        return {s: signal.signal(s, h) for s, h in ((signal.SIGINT, _on_sigint), (signal.SIGTERM, _on_sigterm))}
    except ValueError:              # not the main thread
        return None


def restore(old: dict | None) -> None:
    for s, h in (old or {}).items():
        signal.signal(s, h)


def check() -> None:
    """Raise again a signal received but swallowed on the way."""
    if RECEIVED:
        raise Terminated() if RECEIVED[-1] == "SIGTERM" else KeyboardInterrupt
