"""Exceptions shared by the command line and the commands it dispatches to (a
module of its own, so that ``python -m ssmm.cli`` and the ``ssmm`` entry point
raise and catch the same class)."""
from derive.errors import InputError


class UsageError(InputError):
    """Bad command-line input: reported as one line, exit status 2."""
