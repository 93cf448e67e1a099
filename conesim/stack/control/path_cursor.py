"""The car's place on a path: arc length, signed offset and the segment it is on.

One definition for everyone who asks "where am I on the path": the env's observation and
progress reward, and pure pursuit's cross-track and heading errors. Segments and arc
lengths are computed once per path; :meth:`PathCursor.project` searches a window of
segments, so a forward-moving caller pays for the window, not the path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from conesim.msgs import Path2D, wrap_angle


@dataclass
class PathCursor:
    """The car's projection on one planned path: arc lengths, segments and a forward
    index (the segments are computed once per path, not per step)."""

    path: Path2D
    s_m: np.ndarray
    seg_m: np.ndarray
    seg_len2_m2: np.ndarray
    index: int = 0

    @classmethod
    def of(cls, path: Path2D) -> PathCursor:
        xy = path.xy_map_m
        seg = np.diff(xy, axis=0)
        len2 = np.einsum("ij,ij->i", seg, seg)
        s = np.concatenate([[0.0], np.cumsum(np.sqrt(len2))])
        return cls(path=path, s_m=s, seg_m=seg, seg_len2_m2=np.maximum(len2, 1e-18))

    def project(self, point_m: np.ndarray, lo: int, hi: int) -> tuple[int, float, float]:
        """The nearest point of segments ``lo..hi-1`` to ``point_m`` (m, ``map``).

        Returns:
            ``(j, s, offset)``: the segment index, the arc length (m) of the foot point,
            and the distance (m) from the foot to the point, + when the point is left of
            the path (the sign of ``segment x (point - foot)``), - right.
        """
        p0 = self.path.xy_map_m[lo:hi]
        d = self.seg_m[lo:hi]
        rel = point_m - p0
        t = np.einsum("ij,ij->i", rel, d) / self.seg_len2_m2[lo:hi]
        np.minimum(np.maximum(t, 0.0, out=t), 1.0, out=t)
        off = rel - t[:, None] * d
        k = int(np.argmin(np.einsum("ij,ij->i", off, off)))
        j = lo + k
        s0, s1 = self.s_m[j : j + 2].tolist()
        ox, oy = off[k].tolist()
        dx, dy = d[k].tolist()
        cross = dx * oy - dy * ox
        return j, s0 + t.item(k) * (s1 - s0), math.copysign(math.hypot(ox, oy), cross)

    def tangent_yaw_rad(self, j: int) -> float:
        """The heading (rad, ``map``) of segment ``j``."""
        dx, dy = self.seg_m[j].tolist()
        return math.atan2(dy, dx)


def cross_track_error_m(pose_xy_m: np.ndarray, path: Path2D) -> float:
    """Signed distance (m) from a point to the nearest point of ``path``: + when the path
    lies left of the point, - right (0 for a path of fewer than 2 points)."""
    if len(path.xy_map_m) < 2:
        return 0.0
    cur = PathCursor.of(path)
    return -cur.project(np.asarray(pose_xy_m, dtype=np.float64), 0, len(cur.seg_m))[2]


def heading_error_rad(pose_xy_m: np.ndarray, yaw_rad: float, path: Path2D) -> float:
    """Tangent yaw of the nearest path segment minus ``yaw_rad`` (rad, wrapped)."""
    if len(path.xy_map_m) < 2:
        return 0.0
    cur = PathCursor.of(path)
    j = cur.project(np.asarray(pose_xy_m, dtype=np.float64), 0, len(cur.seg_m))[0]
    return float(wrap_angle(cur.tangent_yaw_rad(j) - yaw_rad))
