"""Exceptions of ssmm.data (free of heavy imports: ssmm/cli.py imports them)."""
from __future__ import annotations

from derive.errors import InputError


class LogError(InputError):
    """A problem in a measured log (or a data-command option): one line naming the
    column or line; ``ssmm`` prints it and exits with status 2."""


class ApplyError(RuntimeError):
    """``identify --apply`` could not complete (e.g. regeneration failed); the model
    file and the generated code were restored.  Exit status 1."""
