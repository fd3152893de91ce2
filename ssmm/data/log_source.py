"""Log sources: readers of a log in another format than the measured-log CSV, by which the
reader (ssmm/data/logs.py ``read_log``) takes, say, a ROS 2 bag where a log is expected.

data/ sits below the formats' packages, so it names none of them: a package registers its
source when it is imported (ssmm/bag/__init__.py registers the bag), and the commands that
read logs import it (ssmm/cli.py, the fleet's workers, the view).  A source turns its input
into the CSV text the reader validates, so every source gives the same table as its CSV."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable


@dataclass(frozen=True)
class LogSource:
    name: str                                    # for messages: "ROS 2 bag"
    recognises: Callable[[Path], bool]           # path -> is it this source's format
    csv_text: Callable[..., tuple]               # (path, topic_map, model) -> (CSV text, metadata, notice lines)
    takes_map: bool = False                      # a --map (topic map) means this source


SOURCES: list[LogSource] = []


def register(source: LogSource) -> None:
    """Add a source (once per name: a package imported twice registers once)."""
    if all(s.name != source.name for s in SOURCES):
        SOURCES.append(source)


def source_for(path: Path, topic_map=None) -> LogSource | None:
    """The source that reads ``path`` (None: the CSV reader): the first registered source
    that recognises it, or, with a topic map, the one that takes maps (which then says
    when the path is not of its format)."""
    for s in SOURCES:
        if (topic_map is not None and s.takes_map) or s.recognises(path):
            return s
    return None
