"""A bag where a measured log is expected (``ssmm residual`` / ``identify`` with ``--map``):
imported in memory into the CSV text ``ssmm bag import`` would write, so that the measured-log
reader (ssmm/data/logs.py) validates it and gives the same table as from the CSV file."""
from __future__ import annotations

from pathlib import Path

from .errors import BagError
from .importer import import_bag, summary_lines
from .read import is_bag
from .topic_map import load_map


def bag_log_text(path: Path | str, topic_map: Path | str | None = None, model=None) -> tuple[str, dict, list]:
    """(CSV text, metadata, import summary lines) of the bag at `path` read through
    `topic_map` (default: the default map, or one from the bag's standard messages), for
    ``model``'s joints (default: the built-in model)."""
    path = Path(path)
    if not is_bag(path):
        raise BagError(f"{path}: --map names a topic map, but this log is not a ROS 2 bag "
                       "(a folder with metadata.yaml, a .mcap or a .db3 file)")
    from .read import topics  # lazy: loaded when a bag is read
    bag = import_bag(path, load_map(topic_map, model, {t: typ for t, (typ, n, _) in topics(path).items() if n}))
    return bag.csv_text(), bag.meta, [f"{path.name}: {line}" for line in summary_lines(bag.report)]
