"""Exceptions of ssmm.bag (free of heavy imports: the CLI imports them)."""
from __future__ import annotations

from ..data.errors import LogError


class BagError(LogError):
    """A problem in a bag, a topic map or a bag option: one line naming the bag, topic,
    message or map field; ``ssmm`` prints it and exits with status 2, nothing written."""
