"""Sums over the design's time blocks (ssmm/data/identify/fit.py: the block-weighted normal
equations): the runs of a sorted block-id array, ranges that split it only between blocks,
and a block's sum in one reduceat."""
from __future__ import annotations

import numpy as np


def blocks(b):
    """(block, first, end) of each run of the sorted block ids b (blocks are contiguous in time)."""
    if not len(b):
        return []
    blocks, starts = np.unique(b, return_index=True)
    return zip(blocks, starts, np.append(starts[1:], len(b)))


def whole_blocks(b, rows: int = 1 << 15):
    """[lo, hi) ranges of about `rows` samples each that split the sorted block ids b only
    between blocks (a block's sum is then computed from the same samples in one piece)."""
    if not len(b):
        return []
    starts = np.flatnonzero(np.diff(b)) + 1
    cuts = [0]
    for s in starts:
        if s - cuts[-1] >= rows:
            cuts.append(int(s))
    return list(zip(cuts, cuts[1:] + [len(b)]))


def block_sum(out, b, x):
    """out[k] += Σ x[i] over the samples i of block k; b (block of each sample) is sorted
    (blocks are contiguous in time), so one reduceat replaces a scatter-add."""
    if not len(b):
        return
    blocks, starts = np.unique(b, return_index=True)
    out[blocks] += np.add.reduceat(x, starts, axis=0)
