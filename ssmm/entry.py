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
    cluster = sys.modules.get("ssmm.fleet.cluster")
    if getattr(cluster, "ENDED", False):      # a fleet ended by Ctrl-C: its processes are gone; Dask's
        sys.stdout.flush()                    # exit handlers would try to close them again
        sys.stderr.flush()
        os._exit(code)
    return code


if __name__ == "__main__":
    sys.exit(main())
