"""Class votes in the cone map (Formula Student colours)."""

from __future__ import annotations

import numpy as np

from conesim.msgs import ConeDetection, Pose2D
from conesim.stack.mapping.cone_map import ConeMap

ORIGIN = Pose2D(0.0, 0.0, 0.0)


def _det(x: float, y: float, cls: str | None, prob: float = 1.0) -> ConeDetection:
    return ConeDetection(np.array([x, y]), 1.0, 0.0, cone_class=cls, class_prob=prob)


def test_the_class_with_most_evidence_wins_not_the_first() -> None:
    m = ConeMap()
    # First seen as yellow (0.6), then twice as blue (0.9 each): votes blue 1.8 > yellow 0.6.
    m.add(ORIGIN, [_det(10.0, 2.0, "yellow", 0.6)])
    assert m.cone_class_names == ["yellow"]
    m.add(ORIGIN, [_det(10.1, 2.0, "blue", 0.9)])
    # blue 0.9 > yellow 0.6 already
    assert m.cone_class_names == ["blue"]
    assert m.classes_changed
    m.add(ORIGIN, [_det(10.0, 2.1, "blue", 0.9)])
    np.testing.assert_allclose(m.class_votes[0], [1.8, 0.6, 0.0, 0.0])
    assert not m.classes_changed
    # the position stays the first detection's (the thesis' map)
    np.testing.assert_array_equal(m.cones_xy_map_m, [[10.0, 2.0]])


def test_ties_keep_the_first_class() -> None:
    m = ConeMap()
    m.add(ORIGIN, [_det(5.0, -2.0, "yellow", 0.5)])
    m.add(ORIGIN, [_det(5.0, -2.0, "blue", 0.5)])
    assert m.cone_class_names == ["yellow"]


def test_votes_go_to_the_nearest_cone_of_several() -> None:
    m = ConeMap()
    m.add(ORIGIN, [_det(5.0, 2.0, "blue"), _det(5.0, -2.0, "yellow")])
    # a detection 0.3 m from the yellow cone votes there, not on the blue one 3.7 m away
    m.add(ORIGIN, [_det(5.0, -1.7, "orange")] * 2)
    np.testing.assert_allclose(m.class_votes, [[1, 0, 0, 0], [0, 1, 2, 0]])
    assert m.cone_class_names == ["blue", "orange"]


def test_binary_detections_leave_classes_unknown() -> None:
    m = ConeMap()
    m.add(ORIGIN, [_det(5.0, 2.0, None, 0.0)])
    assert m.cone_classes.tolist() == [-1]
    assert m.cone_class_names == [None]
