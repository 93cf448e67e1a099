"""Cosine slalom planner: a global discrete path passing cones alternately left and right.

Source: the reference thesis, section "Path Planner"
(``shared/reference/cone_detection_thesis.tex``). The path is built in ``map``:

1. No cone mapped: a straight path ahead of the start pose (``straight_length_m``).
2. Cones are put in course order (:func:`order_cones_along_course`).
3. Start point to the pass point of cone 1: a cosine over the phase ``0..pi/4``,
   in the start-pose frame (x along the start heading), stretched to the pass point
   ``(X, Y)``: ``x = X u``, ``y = Y (1 - cos(pi/4 u)) / (1 - cos(pi/4))``, ``u`` in
   ``[0, 1]``. It leaves the start tangent to the start heading and ends beside cone 1;
   its end slope is ``1.90 Y / X``.
4. Cone ``i`` to cone ``i+1``: a half-period cosine in the frame rotated to the segment
   direction and stretched to its length ``L``:
   ``y(u) = s_i * offset_m * cos(pi u)``, with ``s_i = -side_i`` (the path lies on the
   other side of the cone than the cone lies of the path), sides alternating.
5. Where two segments meet beside a cone with different directions their end and start
   points differ by the turn angle around the cone: a gap is filled with points on the
   arc of radius ``offset_m`` around the cone; an overlap (the path would fold back) is
   cut on the bisector of the two pass points, removing the overlapping points, and the
   corner this leaves is rounded with a quadratic Bezier over ``offset_m`` each side
   (the cone is on the outside of that turn, so rounding only moves the path away).
6. After the last cone: a run-out, a cosine ``(1 + cos(pi u)) / 2`` from the pass point
   back to the axis of the last cone segment, then straight, ``runout_m`` in all.
7. Safety pass: any point closer than ``offset_m`` to a cone is pushed radially onto the
   circle of radius ``offset_m`` (this catches the start cosine's non-tangent arrival at
   cone 1 and cone spacings under ``pi * offset_m``, where the segment cosine alone
   would cut inside the circle), then the path is resampled at ``point_spacing_m``.

Side convention (matches :class:`conesim.msgs.Path2D`): ``+1`` = the cone lies left of
the path (the car keeps it on its left), ``-1`` = right. ``first_cone_side="right"``
means the first cone (in course order) lies on the car's right when it is passed: the
path runs ``offset_m`` to the left of the cone and its side is ``-1``. Later cones
alternate: +1, -1, ...
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from conesim.msgs import Path2D, Pose2D, wrap_angle

_START_PHASE_RAD = np.pi / 4.0


class CosineSlalomConfig(BaseModel):
    """Configuration of the cosine slalom planner.

    Attributes:
        offset_m: lateral distance (m) between a cone and the path where it is passed.
        point_spacing_m: arc-length spacing (m) of the output path points.
        first_cone_side: where the first cone (in course order) lies relative to the
            car: ``"right"`` means the car passes to the left of it (side ``-1``).
        runout_m: length (m) of the run-out after the last cone.
        straight_length_m: length (m) of the straight path while no cone is mapped.
    """

    model_config = ConfigDict(extra="forbid")

    # 2.0 m: the eRod is 1.62 m wide (0.81 m half width) and a cone base 0.29 m, so
    # pure pursuit cutting the cosine by ~0.5 m still leaves ~0.5 m clearance.
    offset_m: float = Field(2.0, gt=0.0, le=10.0)
    point_spacing_m: float = Field(0.25, gt=0.01, le=5.0)
    first_cone_side: Literal["left", "right"] = "right"
    runout_m: float = Field(15.0, ge=0.0, le=500.0)
    straight_length_m: float = Field(40.0, gt=0.0, le=1000.0)


def order_cones_along_course(start_pose: Pose2D, cones_xy_map_m: np.ndarray) -> np.ndarray:
    """Orders cones along the course: a greedy nearest-neighbour chain from the start.

    From the current point (first the start position, then the last chosen cone) the
    next cone is the remaining one with the smallest cost ``d * (2 - cos(theta))``,
    ``d`` its distance and ``theta`` the angle between the current travel direction
    (first the start heading, then the direction of the last chain link) and the
    direction to it. Straight ahead costs ``d``, sideways ``2 d``, behind ``3 d``, so a
    curved sequence (an FS-like course) is followed cone by cone while cones behind are
    put last. Ties go to the lower index.

    Args:
        start_pose: start pose of ``base`` in ``map``.
        cones_xy_map_m: (M, 2) cones in ``map`` (m).

    Returns:
        (M,) int64 indices into ``cones_xy_map_m`` in course order.
    """
    cones = np.asarray(cones_xy_map_m, dtype=np.float64).reshape(-1, 2)
    remaining = list(range(len(cones)))
    point = np.array([start_pose.x_m, start_pose.y_m])
    heading = np.array([np.cos(start_pose.yaw_rad), np.sin(start_pose.yaw_rad)])
    order: list[int] = []
    while remaining:
        delta = cones[remaining] - point
        dist = np.hypot(delta[:, 0], delta[:, 1])
        cos_theta = (delta @ heading) / np.maximum(dist, 1e-9)
        best = remaining[int(np.argmin(dist * (2.0 - cos_theta)))]
        order.append(best)
        remaining.remove(best)
        step = cones[best] - point
        if np.hypot(*step) > 1e-9:
            heading = step / np.hypot(*step)
        point = cones[best]
    return np.asarray(order, dtype=np.int64)


def _left_normal(direction: np.ndarray) -> np.ndarray:
    return np.array([-direction[1], direction[0]])


def _unit(vector: np.ndarray) -> np.ndarray:
    return vector / max(float(np.hypot(*vector)), 1e-12)


def _straight(pose: Pose2D, length_m: float, spacing_m: float) -> np.ndarray:
    n = max(2, int(np.ceil(length_m / spacing_m)) + 1)
    x_m = np.linspace(0.0, length_m, n)
    return pose.transform_to_map(np.column_stack([x_m, np.zeros(n)]))


def _start_cosine(start_pose: Pose2D, pass_xy_m: np.ndarray, n: int) -> np.ndarray:
    """Phase 0..pi/4 cosine from the start point to the first pass point (in ``map``)."""
    x_end_m, y_end_m = start_pose.transform_to_base(pass_xy_m)[0]
    start = np.array([[start_pose.x_m, start_pose.y_m]])
    if x_end_m <= 1e-3:  # pass point beside or behind the start: no cosine fits
        return np.vstack([start, pass_xy_m[None, :]])
    u = np.linspace(0.0, 1.0, n)
    y_m = y_end_m * (1.0 - np.cos(_START_PHASE_RAD * u)) / (1.0 - np.cos(_START_PHASE_RAD))
    return start_pose.transform_to_map(np.column_stack([x_end_m * u, y_m]))


def _n_fine(length_m: float, spacing_m: float) -> int:
    """Number of raw samples on a piece: four per output spacing, at least eight."""
    return max(8, int(np.ceil(4.0 * length_m / spacing_m)) + 1)


def _segment_cosine(c0: np.ndarray, c1: np.ndarray, s: float, offset_m: float, n: int):
    """Half-period cosine from beside ``c0`` to beside ``c1``; returns (points, u)."""
    direction = _unit(c1 - c0)
    length_m = float(np.hypot(*(c1 - c0)))
    u = np.linspace(0.0, 1.0, n)
    xy = (
        c0
        + np.outer(u * length_m, direction)
        + np.outer(s * offset_m * np.cos(np.pi * u), _left_normal(direction))
    )
    return xy, u


def _progress_rad(xy: np.ndarray, cone: np.ndarray, phi_ref_rad: float, w: float) -> np.ndarray:
    """Angle (rad) around ``cone`` from ``phi_ref_rad``, positive along the pass direction."""
    phi = np.arctan2(xy[:, 1] - cone[1], xy[:, 0] - cone[0])
    return w * wrap_angle(phi - phi_ref_rad)


def _join_at_cone(
    tail: tuple[np.ndarray, np.ndarray],
    head: tuple[np.ndarray, np.ndarray],
    cone: np.ndarray,
    side: int,
    turn_rad: float,
    config: CosineSlalomConfig,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fills the gap or removes the overlap where two segments meet beside ``cone``.

    Args:
        tail: (points, u) of the segment ending beside the cone.
        head: (points, u) of the segment starting beside the cone.
        cone: (2,) cone position in ``map`` (m).
        side: +1 the cone lies left of the path, -1 right.
        turn_rad: direction of the outgoing segment minus that of the incoming one.
        config: planner configuration.

    Returns:
        ``(keep_tail, filler, keep_head)``: bool masks of the points to keep on each
        segment and the (F, 2) filler points on the arc of radius ``offset_m``.
    """
    tail_xy, tail_u = tail
    head_xy, head_u = head
    # Passing with the cone on its left the car goes counter-clockwise around it.
    w = float(side)
    end = tail_xy[-1]
    phi_end_rad = float(np.arctan2(end[1] - cone[1], end[0] - cone[0]))
    # The pass point rotates with the segment direction: the head starts turn_rad on.
    psi_start_rad = w * turn_rad
    keep_tail = np.ones(len(tail_xy), dtype=bool)
    keep_head = np.ones(len(head_xy), dtype=bool)
    filler = np.zeros((0, 2))
    if psi_start_rad > 0.0:  # gap: arc at offset_m around the cone
        step_rad = 0.25 * config.point_spacing_m / config.offset_m
        n = int(np.ceil(psi_start_rad / step_rad))
        phi = phi_end_rad + w * np.linspace(0.0, psi_start_rad, n + 1)[1:-1]
        filler = cone + config.offset_m * np.column_stack([np.cos(phi), np.sin(phi)])
    elif psi_start_rad < 0.0:  # overlap: cut both on the bisector of the pass points
        cut_rad = 0.5 * psi_start_rad
        keep_tail = ~((tail_u >= 0.5) & (_progress_rad(tail_xy, cone, phi_end_rad, w) > cut_rad))
        keep_head = ~((head_u <= 0.5) & (_progress_rad(head_xy, cone, phi_end_rad, w) < cut_rad))
        filler = _round_corner(tail_xy, keep_tail, head_xy, keep_head, config.offset_m)
    return keep_tail, filler, keep_head


def _round_corner(
    tail_xy: np.ndarray,
    keep_tail: np.ndarray,
    head_xy: np.ndarray,
    keep_head: np.ndarray,
    radius_m: float,
) -> np.ndarray:
    """Replaces the corner left by an overlap cut with a quadratic Bezier (in place masks).

    The last ``radius_m`` of the kept tail and the first ``radius_m`` of the kept head
    are dropped and bridged by a Bezier curve with the cut corner as control point. The
    cone lies outside the turn, so the curve (inside the corner) only moves away from it.

    Returns:
        (F, 2) points of the bridge, end points excluded.
    """
    tail_idx = np.flatnonzero(keep_tail)
    head_idx = np.flatnonzero(keep_head)
    if len(tail_idx) < 2 or len(head_idx) < 2:
        return np.zeros((0, 2))
    corner = 0.5 * (tail_xy[tail_idx[-1]] + head_xy[head_idx[0]])
    tail_far = tail_idx[np.hypot(*(tail_xy[tail_idx] - corner).T) >= radius_m]
    head_far = head_idx[np.hypot(*(head_xy[head_idx] - corner).T) >= radius_m]
    if len(tail_far) == 0 or len(head_far) == 0:
        return np.zeros((0, 2))
    a, b = tail_xy[tail_far[-1]], head_xy[head_far[0]]
    keep_tail[tail_far[-1] + 1 :] = False
    keep_head[: head_far[0]] = False
    t = np.linspace(0.0, 1.0, 33)[1:-1, None]
    return (1.0 - t) ** 2 * a + 2.0 * t * (1.0 - t) * corner + t**2 * b


def _runout(
    cone: np.ndarray,
    direction: np.ndarray,
    side: int,
    length_ref_m: float,
    config: CosineSlalomConfig,
) -> np.ndarray:
    """Cosine from beside the last cone back to its axis, then straight (in ``map``)."""
    if config.runout_m <= 0.0:
        return np.zeros((0, 2))
    blend_m = min(config.runout_m, max(length_ref_m, np.pi * config.offset_m))
    n = max(2, int(np.ceil(4.0 * config.runout_m / config.point_spacing_m)) + 1)
    x_m = np.linspace(0.0, config.runout_m, n)
    y_m = np.where(
        x_m < blend_m,
        -side * config.offset_m * 0.5 * (1.0 + np.cos(np.pi * np.minimum(x_m / blend_m, 1.0))),
        0.0,
    )
    return cone + np.outer(x_m, direction) + np.outer(y_m, _left_normal(direction))


def _push_out_of_cones(xy: np.ndarray, cones: np.ndarray, offset_m: float) -> np.ndarray:
    """Moves points closer than ``offset_m`` to a cone radially onto its circle."""
    out = xy.copy()
    for cone in cones:
        delta = out - cone
        dist = np.hypot(delta[:, 0], delta[:, 1])
        inside = (dist < offset_m) & (dist > 1e-9)
        out[inside] = cone + delta[inside] * (offset_m / dist[inside])[:, None]
    return out


def resample_path(xy: np.ndarray, spacing_m: float) -> np.ndarray:
    """Resamples a polyline at (nearly) uniform arc-length spacing.

    Args:
        xy: (N, 2) polyline points (m).
        spacing_m: wanted spacing (m); the actual one is ``length / round(length / s)``.

    Returns:
        (K, 2) points from the first to the last point of ``xy``.
    """
    step = np.hypot(*np.diff(xy, axis=0).T)
    keep = np.concatenate([[True], step > 1e-9])
    xy = xy[keep]
    if len(xy) < 2:
        return xy.copy()
    s_m = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    n = max(2, int(round(s_m[-1] / spacing_m)) + 1)
    s_new = np.linspace(0.0, s_m[-1], n)
    return np.column_stack([np.interp(s_new, s_m, xy[:, 0]), np.interp(s_new, s_m, xy[:, 1])])


def plan_cosine_slalom(
    start_pose: Pose2D, cones_xy_map_m: np.ndarray, config: CosineSlalomConfig
) -> Path2D:
    """Plans the thesis' cosine slalom path around the mapped cones.

    Args:
        start_pose: start pose of ``base`` in ``map`` (where the path begins).
        cones_xy_map_m: (M, 2) mapped cones in ``map`` (m), M may be 0.
        config: planner configuration.

    Returns:
        The path in ``map``, points spaced by about ``point_spacing_m``, and
        ``cone_sides`` in the *input* order (+1 cone left of the path, -1 right).
    """
    cones = np.asarray(cones_xy_map_m, dtype=np.float64).reshape(-1, 2)
    if len(cones) == 0:
        xy = _straight(start_pose, config.straight_length_m, config.point_spacing_m)
        return Path2D(xy_map_m=xy, cone_sides=np.zeros(0, dtype=np.int8))
    order = order_cones_along_course(start_pose, cones)
    course = cones[order]
    first_side = -1 if config.first_cone_side == "right" else 1
    sides = first_side * (-1) ** np.arange(len(course))
    start_xy = np.array([start_pose.x_m, start_pose.y_m])
    # Incoming direction of every cone: start -> cone 1, then the segment directions.
    links = np.diff(np.vstack([start_xy, course]), axis=0)
    directions = np.array([_unit(v) for v in links])
    segments = [
        _segment_cosine(
            course[i],
            course[i + 1],
            -sides[i],
            config.offset_m,
            _n_fine(float(np.hypot(*links[i + 1])), config.point_spacing_m),
        )
        for i in range(len(course) - 1)
    ]
    first_dir = directions[1] if len(course) > 1 else directions[0]
    first_pass = course[0] - sides[0] * config.offset_m * _left_normal(first_dir)
    n_start = _n_fine(float(np.hypot(*links[0])), config.point_spacing_m)
    pieces = [_start_cosine(start_pose, first_pass, n_start)]
    keep = [np.ones(len(xy), dtype=bool) for xy, _ in segments]
    fillers = [np.zeros((0, 2)) for _ in segments]
    for k in range(1, len(course) - 1):
        yaw_in = np.arctan2(directions[k][1], directions[k][0])
        yaw_out = np.arctan2(directions[k + 1][1], directions[k + 1][0])
        keep_tail, fillers[k - 1], keep_head = _join_at_cone(
            segments[k - 1],
            segments[k],
            course[k],
            int(sides[k]),
            float(wrap_angle(yaw_out - yaw_in)),
            config,
        )
        keep[k - 1] &= keep_tail
        keep[k] &= keep_head
    for (xy, _), kept, filler in zip(segments, keep, fillers, strict=True):
        pieces.extend([xy[kept], filler])
    last_dir = directions[-1]
    last_len = float(np.hypot(*links[-1]))
    pieces.append(_runout(course[-1], last_dir, int(sides[-1]), last_len, config))
    xy = np.vstack(pieces)
    xy = _push_out_of_cones(xy, cones, config.offset_m)
    xy = resample_path(xy, config.point_spacing_m)
    cone_sides = np.zeros(len(cones), dtype=np.int8)
    cone_sides[order] = sides
    return Path2D(xy_map_m=xy, cone_sides=cone_sides)


class CosineSlalomPlanner:
    """Keeps the current global path and re-plans it when the cone map grows.

    Every re-plan runs :func:`plan_cosine_slalom` from the original start pose with all
    mapped cones (the path is global and discrete). When the new cones all come after
    the mapped ones in course order the path is *extended* (``"extend"``; sides of the
    cones already passed or planned stay as they were, since sides alternate from the
    first cone). When a new cone falls between mapped ones, or the course order of the
    mapped cones changes, the whole path is re-planned and the sides re-assigned in
    order (``"insert"``). ``"straight"`` is a plan with no cone, ``"initial"`` the
    first plan with cones, ``"changed"`` a map whose known cones moved or vanished.

    Args:
        config: planner configuration.
        start_pose: start of the path in ``map``; if None, the pose of the first
            :meth:`update` call is used.
    """

    def __init__(self, config: CosineSlalomConfig | None = None, start_pose: Pose2D | None = None):
        self.config = config if config is not None else CosineSlalomConfig()
        self.start_pose = start_pose
        self.replan_count = 0
        self.last_replan_reason = ""
        self._path: Path2D | None = None
        self._cones_xy_map_m = np.zeros((0, 2))
        self._order = np.zeros(0, dtype=np.int64)

    @property
    def path(self) -> Path2D | None:
        """The current path (None before the first :meth:`update`)."""
        return self._path

    def update(self, cones_xy_map_m: np.ndarray, pose: Pose2D) -> Path2D:
        """Returns the path for the current cone map, re-planning only when it changed.

        Args:
            cones_xy_map_m: (M, 2) mapped cones in ``map`` (m), in map order (a cone map
                only appends, so a known cone keeps its row).
            pose: current pose of ``base`` in ``map``; only the first one is used, as the
                start pose, when none was given.

        Returns:
            The current path; the same object as before when nothing changed.
        """
        if self.start_pose is None:
            self.start_pose = pose
        cones = np.asarray(cones_xy_map_m, dtype=np.float64).reshape(-1, 2)
        n_old = len(self._cones_xy_map_m)
        if self._path is not None and np.array_equal(cones, self._cones_xy_map_m):
            return self._path
        order = order_cones_along_course(self.start_pose, cones)
        if len(cones) == 0:
            reason = "straight"
        elif n_old == 0:
            reason = "initial"
        elif len(cones) < n_old or not np.array_equal(cones[:n_old], self._cones_xy_map_m):
            reason = "changed"
        elif np.array_equal(order[:n_old], self._order):
            reason = "extend"
        else:
            reason = "insert"
        self._path = plan_cosine_slalom(self.start_pose, cones, self.config)
        self._cones_xy_map_m = cones.copy()
        self._order = order
        self.replan_count += 1
        self.last_replan_reason = reason
        return self._path
