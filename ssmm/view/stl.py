"""STL meshes (binary or ASCII) as triangles, for the page (a model file may name one per
shape, derive/geometry.py).  Problems are a ModelError naming the file."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from derive.model import ModelError

MAX_TRIANGLES = 2_000_000


def read_stl(path) -> np.ndarray:
    """(n, 3, 3) float array: n triangles, 3 vertices, xyz."""
    path = Path(path)
    raw = path.read_bytes()
    if len(raw) >= 84:
        n = int.from_bytes(raw[80:84], "little")
        if len(raw) == 84 + 50 * n:                       # binary: 80-byte header, count, 50 bytes a facet
            if n > MAX_TRIANGLES:
                raise ModelError(f"{path}: {n} triangles is more than the view draws ({MAX_TRIANGLES})")
            rec = np.frombuffer(raw, dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]),
                                count=n, offset=84)
            return _checked(path, rec["v"].astype(float))
    try:
        text = raw.decode("ascii")
    except UnicodeDecodeError:
        raise ModelError(f"{path}: not an STL file (neither binary with a matching facet count nor ASCII)") from None
    if not text.lstrip().lower().startswith("solid"):
        raise ModelError(f"{path}: not an STL file (ASCII STL starts with 'solid')")
    nums = re.findall(r"vertex\s+(\S+)\s+(\S+)\s+(\S+)", text)
    if not nums or len(nums) % 3:
        raise ModelError(f"{path}: ASCII STL: {len(nums)} vertices, expected a positive multiple of 3")
    try:
        v = np.array(nums, dtype=float)
    except ValueError:
        raise ModelError(f"{path}: ASCII STL: a vertex coordinate is not a number") from None
    return _checked(path, v.reshape(-1, 3, 3))


def _checked(path: Path, tri: np.ndarray) -> np.ndarray:
    if tri.shape[0] == 0:
        raise ModelError(f"{path}: no triangles")
    if not np.all(np.isfinite(tri)):
        raise ModelError(f"{path}: a vertex coordinate is not finite")
    return tri
