"""A small tf tree: static and time-stamped transforms between named frames, chained by lookup.

Edges are parent <- child transforms as /tf and /tf_static carry them (header.frame_id = parent,
child_frame_id = child, the transform maps child coordinates into the parent). A dynamic edge keeps every
sample; lookups at a time take each dynamic edge's nearest sample within the slop.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from ..transforms import make_transform, quaternion_matrix
from .sync import nearest_within


def transform_matrix(transform: object) -> np.ndarray:
    """geometry_msgs/Transform (translation, rotation) -> 4 x 4."""
    t, q = transform.translation, transform.rotation  # type: ignore[attr-defined]
    return make_transform(quaternion_matrix(q.x, q.y, q.z, q.w), (t.x, t.y, t.z))


def pose_matrix(pose: object) -> np.ndarray:
    """geometry_msgs/Pose (position, orientation) -> 4 x 4."""
    p, q = pose.position, pose.orientation  # type: ignore[attr-defined]
    return make_transform(quaternion_matrix(q.x, q.y, q.z, q.w), (p.x, p.y, p.z))


def _clean(frame_id: str) -> str:
    return str(frame_id).lstrip("/")


class TfTree:
    """Frames linked by static and dynamic parent <- child transforms."""

    def __init__(self) -> None:
        self.static: dict[str, tuple[str, np.ndarray]] = {}
        self._dynamic: dict[str, tuple[str, list[int], list[np.ndarray]]] = {}
        self._sorted: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    def add(self, parent: str, child: str, transform: np.ndarray, *, stamp_ns: int | None = None) -> None:
        """Add a parent <- child transform; `stamp_ns` None makes it static."""
        parent, child = _clean(parent), _clean(child)
        if stamp_ns is None:
            self.static[child] = (parent, np.asarray(transform, dtype=np.float64))
            return
        entry = self._dynamic.setdefault(child, (parent, [], []))
        entry[1].append(int(stamp_ns))
        entry[2].append(np.asarray(transform, dtype=np.float64))
        self._sorted.pop(child, None)

    def add_message(self, message: object, *, static: bool) -> None:
        """Add every TransformStamped of a tf2_msgs/TFMessage."""
        for item in message.transforms:  # type: ignore[attr-defined]
            stamp = None if static else item.header.stamp.sec * 10**9 + item.header.stamp.nanosec
            self.add(item.header.frame_id, item.child_frame_id, transform_matrix(item.transform), stamp_ns=stamp)

    def prune(self, before_ns: int) -> None:
        """Forget the dynamic samples stamped before `before_ns` (a live stream keeps only recent ones); each
        edge keeps its newest sample."""
        for child, (parent, stamps, values) in list(self._dynamic.items()):
            keep = [i for i, stamp in enumerate(stamps) if stamp >= before_ns] or [len(stamps) - 1]
            if len(keep) < len(stamps):
                self._dynamic[child] = (parent, [stamps[i] for i in keep], [values[i] for i in keep])
                self._sorted.pop(child, None)

    def clear_dynamic(self) -> None:
        """Forget every dynamic sample (time went back: a replayed or restarted stream)."""
        self._dynamic.clear()
        self._sorted.clear()

    @property
    def frames(self) -> set[str]:
        """Every frame named by an edge."""
        edges = {child: parent for child, (parent, _) in self.static.items()}
        edges.update({child: parent for child, (parent, *_) in self._dynamic.items()})
        return set(edges) | set(edges.values())

    def _parent(self, child: str) -> str | None:
        if child in self.static:
            return self.static[child][0]
        if child in self._dynamic:
            return self._dynamic[child][0]
        return None

    def _edge(self, child: str, t_ns: int | None, slop_ns: int) -> np.ndarray | None:
        if child in self.static:
            return self.static[child][1]
        if t_ns is None:
            return None
        if child not in self._sorted:
            _, stamps, values = self._dynamic[child]
            order = np.argsort(stamps, kind="stable")
            self._sorted[child] = (np.asarray(stamps, dtype=np.int64)[order], np.stack(values)[order])
        stamps, values = self._sorted[child]
        index = nearest_within(stamps, t_ns, slop_ns)
        return None if index < 0 else values[index]

    def root_of(self, frame: str) -> str:
        """The top of `frame`'s chain of parents."""
        frame, seen = _clean(frame), set()
        while (parent := self._parent(frame)) is not None and frame not in seen:
            seen.add(frame)
            frame = parent
        return frame

    def _chain(self, frame: str) -> list[str]:
        chain, seen = [_clean(frame)], set()
        while (parent := self._parent(chain[-1])) is not None and chain[-1] not in seen:
            seen.add(chain[-1])
            chain.append(parent)
        return chain

    def lookup(self, target: str, source: str, *, t_ns: int | None = None, slop_ns: int = 0) -> np.ndarray | None:
        """target <- source 4 x 4, or None when the frames are not connected (or a dynamic edge has no sample).

        Without `t_ns` only static edges are used.
        """
        up_source, up_target = self._chain(source), self._chain(target)
        common = next((f for f in up_source if f in set(up_target)), None)
        if common is None:
            return None

        def to_common(chain: list[str]) -> np.ndarray | None:
            result = np.eye(4)
            for child in chain[: chain.index(common)]:
                edge = self._edge(child, t_ns, slop_ns)
                if edge is None:
                    return None
                result = edge @ result
            return result

        common_source, common_target = to_common(up_source), to_common(up_target)
        if common_source is None or common_target is None:
            return None
        return np.linalg.inv(common_target) @ common_source

    def children(self) -> dict[str, list[str]]:
        """parent -> children (static and dynamic), for reports."""
        tree: dict[str, list[str]] = defaultdict(list)
        for child in sorted(set(self.static) | set(self._dynamic)):
            tree[str(self._parent(child))].append(child)
        return dict(tree)
