"""Batch decoding of CDR messages that share a layout (fast path of ssmm/bag/read.py).

A recorder writes a stream's messages with the same frame ids, joint names and array
lengths, so each field sits at the same byte offset in every message.  ``layout`` walks one
message with its type definition (the bag's, from rosbags' typestore) by the CDR rules that
rosbags' own deserialiser generates (little-endian, 4-byte encapsulation header; every field
aligned to its size, strings and sequence counts to 4; a sequence of primitives aligned only
when non-empty) and records every field's offset and every length prefix.  A message whose
size and length prefixes equal the walked one's has the same layout (the offsets after a
prefix depend only on its value), so its fields are read by numpy at those offsets for all
messages at once.  ``Batch`` groups a stream's messages by layout (walking each new one) and
checks every group against the general deserialiser on its first and last message; the
caller falls back to the deserialiser where this path says None.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass, field

import numpy as np

SIZES = {"bool": 1, "byte": 1, "char": 1, "int8": 1, "uint8": 1, "int16": 2, "uint16": 2, "int32": 4,
         "uint32": 4, "float32": 4, "int64": 8, "uint64": 8, "float64": 8}
DTYPES = {"bool": "?", "byte": "u1", "char": "u1", "int8": "i1", "uint8": "u1", "int16": "<i2", "uint16": "<u2",
          "int32": "<i4", "uint32": "<u4", "float32": "<f4", "int64": "<i8", "uint64": "<u8", "float64": "<f8"}
MAX_LAYOUTS = 16                           # more: not a recorder's stream; the deserialiser reads it
HEADER = 4                                 # CDR encapsulation: 0x00 0x01 (little-endian) + options
BASE, NAME, ARRAY, SEQUENCE = 1, 2, 3, 4   # rosbags.interfaces.Nodetype


class Unsupported(Exception):
    """A type or encoding this path does not read (the general deserialiser does)."""


@dataclass
class Layout:
    size: int
    numbers: dict = field(default_factory=dict)   # path -> (offset, dtype, count or None)
    strings: dict = field(default_factory=dict)   # path -> [(offset, nbytes)] (one per string)
    prefixes: list = field(default_factory=list)  # (offset, value) of every length prefix



def _align(pos: int, n: int) -> int:
    return (pos + n - 1) & -n


def layout(fielddefs: dict, msgtype: str, buf: bytes) -> Layout:
    if len(buf) < HEADER or buf[0] != 0 or buf[1] != 1:      # CDR_LE; not XCDR2 nor big-endian
        raise Unsupported("not little-endian plain CDR")
    out = Layout(len(buf))
    data = memoryview(buf)[HEADER:]

    def u32(pos):
        if pos + 4 > len(data):
            raise Unsupported("short message")
        return struct.unpack_from("<I", data, pos)[0]

    def string(pos, path):
        pos = _align(pos, 4)
        n = u32(pos)
        out.prefixes.append((pos, n))
        out.strings.setdefault(path, []).append((HEADER + pos + 4, max(n - 1, 0)))
        return pos + 4 + n

    def element(desc, pos, path, count=None):
        kind, detail = desc
        if kind == NAME:
            return walk(detail, pos, path)
        if detail[0] == "string":
            return string(pos, path)
        if detail[0] not in SIZES:
            raise Unsupported(detail[0])
        size = SIZES[detail[0]]
        if count == 0:
            out.numbers[path] = (HEADER + pos, DTYPES[detail[0]], 0)
            return pos
        pos = _align(pos, size)
        out.numbers[path] = (HEADER + pos, DTYPES[detail[0]], count)
        return pos + size * (count or 1)

    def walk(name, pos, prefix):
        for fname, (kind, detail) in fielddefs[name][1]:
            path = f"{prefix}{fname}"
            if kind in (BASE, NAME):
                pos = element((kind, detail), pos, path if kind == BASE else path + ".")
            else:
                sub, n = detail
                if kind == SEQUENCE:
                    pos = _align(pos, 4)
                    n = u32(pos)
                    out.prefixes.append((pos, n))
                    pos += 4
                if sub[0] == BASE and sub[1][0] != "string":
                    pos = element(sub, pos, path, n)
                else:
                    for i in range(n):
                        pos = element(sub, pos, f"{path}[{i}]" + ("." if sub[0] == NAME else ""))
        return pos

    end = walk(msgtype, 0, "")
    if end > len(data):
        raise Unsupported("short message")
    return out


class Batch:
    """The messages of one stream, grouped by layout; ``numbers(path)`` reads a field of all of
    them.  Construction raises Unsupported when a group's values differ from the general
    deserialiser's (the walk's rules would then not be this encoding's)."""

    def __init__(self, fielddefs: dict, msgtype: str, bufs: list, deserialize, checks: dict):
        """checks: path -> function(message object) giving that field's value(s), compared on
        the first and last message of every layout group."""
        self.bufs = bufs
        self.layouts: list[Layout] = []
        self.groups: list[list[int]] = []
        self._arrays: list[np.ndarray] = []
        sizes = np.array([len(b) for b in bufs])
        left = np.arange(len(bufs))
        while left.size:
            if len(self.layouts) == MAX_LAYOUTS:
                raise Unsupported(f"more than {MAX_LAYOUTS} layouts")
            lay = layout(fielddefs, msgtype, bufs[left[0]])
            cand = left[sizes[left] == lay.size]
            arr = np.frombuffer(b"".join(bufs[k] for k in cand), dtype=np.uint8).reshape(len(cand), lay.size)
            same = np.ones(len(cand), dtype=bool)
            for off, value in lay.prefixes:              # the same prefixes: the same layout
                at = HEADER + off
                same &= np.ascontiguousarray(arr[:, at:at + 4]).view("<u4")[:, 0] == value
            self.layouts.append(lay)
            self.groups.append(cand[same].tolist())
            self._arrays.append(arr[same])
            left = np.setdiff1d(left, cand[same], assume_unique=True)
        for g, idx in enumerate(self.groups):
            for k in {idx[0], idx[-1]}:
                msg = deserialize(bufs[k], msgtype)
                for path, ref in checks.items():
                    got = self.numbers(path, group=g)[idx.index(k)]
                    if not np.array_equal(np.asarray(ref(msg), dtype=float).ravel(), got.ravel()):
                        raise Unsupported(f"{path}: batch decoding disagrees with the deserialiser")

    def numbers(self, path: str, group: int | None = None) -> np.ndarray:
        """(N, count) float values of a numeric field (count 1 for a scalar) in message order."""
        groups = range(len(self.groups)) if group is None else [group]
        parts = []
        for g in groups:
            lay, arr = self.layouts[g], self._arrays[g]
            if path not in lay.numbers:
                raise Unsupported(f"{path}: not a numeric field")
            off, dtype, count = lay.numbers[path]
            n = 1 if count is None else count
            width = np.dtype(dtype).itemsize * n
            parts.append(np.ascontiguousarray(arr[:, off:off + width]).view(dtype).reshape(len(arr), n).astype(float))
        if group is not None:
            return parts[0]
        widths = {p.shape[1] for p in parts}
        if len(widths) != 1:
            raise Unsupported(f"{path}: lengths differ between messages")
        out = np.empty((len(self.bufs), widths.pop()))
        for idx, p in zip(self.groups, parts):
            out[idx] = p
        return out

    def strings(self, path_prefix: str) -> list:
        """Per message, the tuple of strings at path_prefix[0], path_prefix[1], ... (or the one
        string at path_prefix)."""
        out = [None] * len(self.bufs)
        for lay, idx in zip(self.layouts, self.groups):
            spans = [s for p, ss in lay.strings.items() if p == path_prefix or p.startswith(path_prefix + "[")
                     for s in ss]
            keys = {}
            for k in idx:
                buf = self.bufs[k]
                raw = tuple(bytes(buf[o:o + n]) for o, n in spans)
                out[k] = keys.get(raw) or keys.setdefault(raw, tuple(r.decode() for r in raw))
        return out
