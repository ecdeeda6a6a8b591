"""Stamp matching and the tf tree, on hand-worked cases."""

from __future__ import annotations

import numpy as np

from core.io.sync import latest_before, match_one_to_one, nearest_within
from core.io.tf import TfTree
from core.transforms import make_transform, rpy_matrix

MS = 1_000_000


def test_one_to_one_takes_closest_pairs_first() -> None:
    pivot = np.array([0, 100, 200, 300]) * MS
    other = np.array([95, 290, 310, 420]) * MS
    # pairs within 100 ms by |dt|: (100, 95) 5, (300, 290) 10, (300, 310) 10, (200, 290) 90, (0, 95) 95;
    # taken in that order, each side once: 100 <- 95, 300 <- 290; 200 and 0 find their partner used
    np.testing.assert_array_equal(match_one_to_one(pivot, other, 100 * MS), [-1, 0, -1, 1])
    # within 120 ms (inclusive) also (200, 310) 110 and (300, 420) 120: 200 <- 310
    np.testing.assert_array_equal(match_one_to_one(pivot, other, 120 * MS), [-1, 0, 2, 1])


def test_one_to_one_never_reuses_a_message_and_handles_empty_and_unsorted() -> None:
    pivot = np.array([0, 10, 20]) * MS
    np.testing.assert_array_equal(match_one_to_one(pivot, np.array([11 * MS]), 50 * MS), [-1, 0, -1])
    np.testing.assert_array_equal(match_one_to_one(pivot, np.array([], np.int64), MS), [-1, -1, -1])
    np.testing.assert_array_equal(match_one_to_one(pivot, np.array([21, 1, 9]) * MS, 2 * MS), [1, 2, 0])


def test_lookups() -> None:
    stamps = np.array([10, 20, 30])
    assert nearest_within(stamps, 24, 5) == 1 and nearest_within(stamps, 26, 5) == 2
    assert nearest_within(stamps, 41, 10) == -1 and nearest_within(np.array([]), 1, 10) == -1
    assert latest_before(stamps, 29) == 1 and latest_before(stamps, 5) == 0 and latest_before(stamps, 99) == 2


def test_tf_chain_through_a_common_ancestor() -> None:
    tree = TfTree()
    lidar = make_transform(rpy_matrix(0.0, 0.2, 0.0), (0.1, 0.0, 0.4))   # base_link <- velodyne
    camera = make_transform(rpy_matrix(0.3, 0.0, 1.0), (0.2, 0.1, 0.2))  # base_link <- camera
    tree.add("base_link", "velodyne", lidar)
    tree.add("/base_link", "camera", camera)
    np.testing.assert_allclose(tree.lookup("base_link", "velodyne"), lidar)
    np.testing.assert_allclose(tree.lookup("velodyne", "base_link"), np.linalg.inv(lidar))
    np.testing.assert_allclose(tree.lookup("velodyne", "camera"), np.linalg.inv(lidar) @ camera, atol=1e-12)
    assert tree.lookup("base_link", "elsewhere") is None
    assert tree.frames == {"base_link", "velodyne", "camera"}


def test_tf_dynamic_edges_use_the_nearest_sample_within_slop() -> None:
    tree = TfTree()
    tree.add("map", "odom", make_transform(translation=(5, 0, 0)))
    for k in range(3):
        tree.add("odom", "base_link", make_transform(translation=(0, k, 0)), stamp_ns=k * 100)
    assert tree.root_of("base_link") == "map"
    np.testing.assert_allclose(tree.lookup("map", "base_link", t_ns=140, slop_ns=50)[:3, 3], [5, 1, 0])
    np.testing.assert_allclose(tree.lookup("map", "base_link", t_ns=160, slop_ns=50)[:3, 3], [5, 2, 0])
    assert tree.lookup("map", "base_link", t_ns=400, slop_ns=50) is None
    assert tree.lookup("map", "base_link") is None  # static-only lookups cannot cross a dynamic edge
