"""Stream synchronization by stamp, in the spirit of ROS's approximate time synchronizer (slop 0.1 s).

The LiDAR is the pivot: every other image-like stream is matched one-to-one to LiDAR messages, a pair only when
their stamps differ by at most the slop, closest pairs first (so a message is never used twice and each LiDAR
scan gets the nearest free partner). Slowly changing streams (poses, camera info, goal) are looked up instead:
the nearest sample within the slop, or the latest one before.
"""

from __future__ import annotations

import numpy as np


def match_one_to_one(pivot_ns: np.ndarray, other_ns: np.ndarray, slop_ns: int) -> np.ndarray:
    """For each pivot stamp (ns), the index of its partner in `other_ns` (ns) within `slop_ns`, or -1.

    Pairs are taken greedily by increasing |dt| (ties: earlier pivot first); each side is used at most once.
    """
    pivot = np.asarray(pivot_ns, dtype=np.int64)
    other = np.asarray(other_ns, dtype=np.int64)
    result = np.full(pivot.size, -1, dtype=np.int64)
    if pivot.size == 0 or other.size == 0:
        return result
    order = np.argsort(other, kind="stable")
    sorted_other = other[order]
    lo = np.searchsorted(sorted_other, pivot - slop_ns, side="left")
    hi = np.searchsorted(sorted_other, pivot + slop_ns, side="right")
    counts = hi - lo
    if counts.sum() == 0:
        return result
    pivot_index = np.repeat(np.arange(pivot.size), counts)
    starts = np.repeat(lo - np.concatenate([[0], np.cumsum(counts)[:-1]]), counts)
    sorted_index = np.arange(counts.sum()) + starts
    dt = np.abs(sorted_other[sorted_index] - pivot[pivot_index])
    used = np.zeros(other.size, dtype=bool)
    for k in np.lexsort((pivot_index, dt)):
        p, o = pivot_index[k], order[sorted_index[k]]
        if result[p] < 0 and not used[o]:
            result[p] = o
            used[o] = True
    return result


def nearest_within(stamps_ns: np.ndarray, t_ns: int, slop_ns: int) -> int:
    """Index of the stamp (sorted ascending, ns) nearest to `t_ns` if within `slop_ns`, else -1."""
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    if stamps.size == 0:
        return -1
    right = int(np.searchsorted(stamps, t_ns))
    candidates = [i for i in (right - 1, right) if 0 <= i < stamps.size]
    best = min(candidates, key=lambda i: abs(int(stamps[i]) - t_ns))
    return best if abs(int(stamps[best]) - t_ns) <= slop_ns else -1


def latest_before(stamps_ns: np.ndarray, t_ns: int) -> int:
    """Index of the last stamp (sorted ascending, ns) at or before `t_ns`; the first one if none is; -1 if empty."""
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    if stamps.size == 0:
        return -1
    return max(int(np.searchsorted(stamps, t_ns, side="right")) - 1, 0)
