"""The ``ssmm`` console script: signals handled from the first instant.

Importing the command line takes seconds (SymPy, NumPy, CasADi); a Ctrl-C or SIGTERM in
that time would end in a KeyboardInterrupt traceback.  This module imports nothing heavy:
it installs the handlers, then imports and runs ssmm.cli (which handles them from there on).
"""
from __future__ import annotations

import os
import signal
import sys


class _Terminated(BaseException):
    pass


def _terminated(signum, frame):
    raise _Terminated


def main() -> int:
    old = signal.signal(signal.SIGTERM, _terminated)
    try:
        from .cli import main as cli_main  # lazy: after the handlers (this import takes seconds)
    except KeyboardInterrupt:
        print("ssmm: interrupted (SIGINT) while starting; nothing written", file=sys.stderr)
        return 130
    except _Terminated:
        print("ssmm: interrupted (SIGTERM) while starting; nothing written", file=sys.stderr)
        return 143
    finally:
        signal.signal(signal.SIGTERM, old)
    code = cli_main()
    if code in (130, 143):                    # interrupted: what was half-done is rolled back
        _exit_now(code)
    return code


def _exit_now(code: int) -> None:
    """Exit at once after an interrupt: the exit handlers run (temporary files), then no
    interpreter teardown (freeing the imported libraries takes about a second).  A fleet
    ended by the interrupt skips the handlers too: its processes are gone, and Dask's
    handlers would try to close them again."""
    import atexit  # lazy: only after an interrupt
    cluster = sys.modules.get("ssmm.fleet.cluster")
    if not getattr(cluster, "ENDED", False):
        try:
            atexit._run_exitfuncs()
        except BaseException:                 # a second Ctrl-C: exit all the same
            pass
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


if __name__ == "__main__":
    sys.exit(main())
