"""Model files loaded once per process: (Model, numeric Tree) by path, modification time
and size.  Its own module so that the simulator (simulate.py) and the model variants
(variants.py) share it without importing each other."""
from __future__ import annotations

from pathlib import Path

from derive.model import build_tree, load_model

_MODELS: dict = {}


def load_tree(path) -> tuple:
    """(Model, numeric Tree) of a model file, cached by path and modification time."""
    path = Path(path)
    st = path.stat()
    key = (str(path.resolve()), st.st_mtime_ns, st.st_size)
    if key not in _MODELS:
        m = load_model(path)
        _MODELS[key] = (m, build_tree(m))
    return _MODELS[key]
