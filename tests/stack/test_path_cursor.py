"""PathCursor: arc length and signed offset, worked by hand on an L-shaped path."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conesim.msgs import Path2D
from conesim.stack.control.path_cursor import PathCursor, cross_track_error_m, heading_error_rad

# (0, 0) -> (10, 0) -> (10, 10): arc lengths 0, 10, 20 m.
L_PATH = Path2D(xy_map_m=np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]]))


def test_project_gives_segment_arc_length_and_side() -> None:
    cur = PathCursor.of(L_PATH)
    np.testing.assert_array_equal(cur.s_m, [0.0, 10.0, 20.0])
    # (4, 1): foot (4, 0) on segment 0, s = 4, 1 m left of the path (+).
    assert cur.project(np.array([4.0, 1.0]), 0, 2) == (0, 4.0, 1.0)
    # (11, 6): foot (10, 6) on segment 1, s = 10 + 6 = 16, right of the path going +y (-).
    assert cur.project(np.array([11.0, 6.0]), 0, 2) == (1, 16.0, -1.0)
    # A window of segment 1 only: (4, 1) - (10, 0) = (-6, 1) along (0, 10) gives
    # t = 10 / 100 = 0.1, foot (10, 1), s = 10 + 1 = 11; offset (-6, 0), 6 m, and
    # cross((0, 10), (-6, 0)) = 0 * 0 - 10 * (-6) = 60 > 0: left of the path (+).
    assert cur.project(np.array([4.0, 1.0]), 1, 2) == (1, 11.0, 6.0)


def test_cross_track_and_heading_error_as_the_controller_reads_them() -> None:
    # The car at (4, 1) sees the path 1 m to its right: -1; facing +x on a +x segment: 0.
    assert cross_track_error_m(np.array([4.0, 1.0]), L_PATH) == -1.0
    assert heading_error_rad(np.array([4.0, 1.0]), 0.0, L_PATH) == 0.0
    # At (11, 6) facing +x, the path (+y) is pi/2 counter-clockwise and 1 m to the left.
    assert heading_error_rad(np.array([11.0, 6.0]), 0.0, L_PATH) == pytest.approx(math.pi / 2)
    assert cross_track_error_m(np.array([11.0, 6.0]), L_PATH) == 1.0
    assert cross_track_error_m(np.zeros(2), Path2D()) == 0.0
