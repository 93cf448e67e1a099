"""Formula Student events judged from the truth: laps, cones down or out, off course.

One :class:`EventJudge` per run of a track course with ``course.drive`` set. After every
control period it reads the car's true pose and the referee's hit cones:

- *Laps* are counted at the start/finish line, the segment between the middle of the
  large orange cones on the car's left at the start and the middle of those on its right
  (FS Handbook: timekeeping at the line of the large orange cones). The reference point is
  the middle of the car's footprint; a crossing is a step of it through the segment in the
  direction the car faced at the start. The first crossing starts lap 1; each further one
  ends a lap. The event is complete after ``laps`` laps. Large orange cones more than 4 m
  ahead of or behind the group nearest the start make a separate finish line
  (acceleration: the run is timed from the start line to the finish line).
- *DOO* (a cone down or out, +2 s each, FS rules D 8): a cone the referee counts as hit
  (touched, tilted over 20 deg or displaced over 5 cm; stricter than the rules' "down or
  out of its marked position").
- *OC* (off course, +10 s each, FS rules D 8): here a wheel's contact point beyond a
  boundary, the line through the blue cones' centres (outside = its left, the track lies
  on its right in driving order) or the yellow cones' (outside = its right); one OC per
  excursion (a wheel out after all four were in). Stricter than the rules' "all four
  wheels outside".
- *Penalised time*: the lap times' sum plus 2 s per DOO and 10 s per OC.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sim.world import World

DOO_PENALTY_S = 2.0
OC_PENALTY_S = 10.0


def side_of_polyline(points_xy: np.ndarray, line_xy: np.ndarray, closed: bool) -> np.ndarray:
    """(N,) signed distance (m) of each point from a polyline: + on its left (driving
    order), - on its right; the sign from the nearest segment.

    Args:
        points_xy: (N, 2) points (m).
        line_xy: (K, 2) the polyline's vertices in order, K >= 2.
        closed: the last vertex joins the first.
    """
    line = np.vstack([line_xy, line_xy[:1]]) if closed else line_xy
    a, d = line[:-1], np.diff(line, axis=0)
    p = np.asarray(points_xy, dtype=np.float64).reshape(-1, 2)
    rel = p[:, None, :] - a[None, :, :]
    length2 = np.maximum(np.einsum("ij,ij->i", d, d), 1e-18)
    t = np.clip(np.einsum("nij,ij->ni", rel, d) / length2, 0.0, 1.0)
    foot = a[None] + t[..., None] * d[None]
    dist = np.hypot(*(p[:, None, :] - foot).transpose(2, 0, 1))
    j = dist.argmin(axis=1)
    rows = np.arange(len(p))
    cross = d[j, 0] * rel[rows, j, 1] - d[j, 1] * rel[rows, j, 0]
    # (Nearest a vertex the first of its two segments decides: the sign can be wrong
    # only within a few centimetres of the line at a sharp corner.)
    return np.where(cross >= 0, 1.0, -1.0) * dist[rows, j]


def segments_cross(p0, p1, q0, q1) -> bool:
    """Whether segment p0-p1 crosses segment q0-q1 (proper or touching at p1)."""

    def orient(a, b, c) -> float:
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    o1, o2 = orient(q0, q1, p0), orient(q0, q1, p1)
    o3, o4 = orient(p0, p1, q0), orient(p0, p1, q1)
    return (o1 > 0) != (o2 > 0) and (o3 > 0) != (o4 > 0) and o1 != 0


@dataclass
class EventState:
    """What the judge has counted so far."""

    crossings_t_s: list[float] = field(default_factory=list)
    oc: int = 0
    out_now: bool = False


class EventJudge:
    """Judges one Formula Student event.

    Args:
        drive: the event's name.
        laps: the laps it is judged over.
        kinds: (N,) each cone's kind (``sim.world.CONE_KINDS``), blue and yellow cones
            in driving order.
        cones_xy_m: (N, 2) the cones in ``map`` (the start pose: the car faces +x).
        wheelbase_m, track_m: the car's wheel positions in ``base`` (rear axle at 0).
        x_ref_m: the reference point that crosses the line, ahead of the rear axle (m).

    Raises:
        ValueError: no large orange cones on both sides of the start heading (no
            start/finish line).
    """

    def __init__(
        self,
        drive: str,
        laps: int,
        kinds: list[str],
        cones_xy_m: np.ndarray,
        wheelbase_m: float,
        track_m: float,
        x_ref_m: float,
    ) -> None:
        self.drive = drive
        self.laps = int(laps)
        xy = np.asarray(cones_xy_m, dtype=np.float64).reshape(-1, 2)
        self.blue_xy_m = xy[[k == "fs_small_blue" for k in kinds]]
        self.yellow_xy_m = xy[[k == "fs_small_yellow" for k in kinds]]
        big = xy[[k == "fs_large_orange" for k in kinds]]
        if not len(big):
            raise ValueError(f"{drive}: no large orange cones (no start/finish line)")
        # The large orange cones within 4 m along the start heading (x) of the one
        # nearest the start make the start line; the rest, if any, a separate finish
        # line (acceleration).
        near = np.abs(big[:, 0] - big[np.hypot(*big.T).argmin(), 0]) <= 4.0
        self.lines_xy_m = [_line(big[near], drive)]
        if (~near).any():
            self.lines_xy_m.append(_line(big[~near], drive))
        self.line_xy_m = self.lines_xy_m[0]
        normals = []
        for a, b in self.lines_xy_m:
            n = np.array([-(b - a)[1], (b - a)[0]])
            normals.append(n if n[0] >= 0 else -n)
        #: each line's normal in the start heading's direction (+x in ``map``)
        self.line_normals = normals
        self.line_normal = normals[0]
        self.closed = {
            "blue": _closes(self.blue_xy_m),
            "yellow": _closes(self.yellow_xy_m),
        }
        half = 0.5 * track_m
        #: wheel contact points in ``base``: rear left, rear right, front left, front right
        self.wheels_base_m = np.array(
            [[0.0, half], [0.0, -half], [wheelbase_m, half], [wheelbase_m, -half]]
        )
        self.x_ref_m = float(x_ref_m)
        self.state = EventState()
        self._ref_prev: np.ndarray | None = None
        self._distance_m = 0.0

    @classmethod
    def from_world(cls, world: World, drive: str, laps: int) -> EventJudge:
        """The judge of ``world``'s cones and car (the reference point: the middle of
        the car's footprint)."""
        v = world.vehicle
        fp = v.footprint_m
        return cls(
            drive,
            laps,
            [c.kind for c in world.cones],
            np.array([[c.x_m, c.y_m] for c in world.cones]),
            v.wheelbase_m,
            v.track_m,
            0.5 * (fp[0] + fp[1]),
        )

    def judge(self, t_s: float, x_m: float, y_m: float, yaw_rad: float) -> None:
        """Counts the line crossings and off-course excursions of one control period
        from the car's true pose at ``t_s``."""
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        ref = np.array([x_m + c * self.x_ref_m, y_m + s * self.x_ref_m])
        if self._ref_prev is not None:
            # the first crossing is of the start line, later ones of the finish line
            k = min(len(self.state.crossings_t_s), len(self.lines_xy_m) - 1)
            a, b = self.lines_xy_m[k]
            forward = float((ref - self._ref_prev) @ self.line_normals[k]) > 0.0
            if segments_cross(self._ref_prev, ref, a, b) and forward:
                self.state.crossings_t_s.append(float(t_s))
            if self.state.crossings_t_s and len(self.state.crossings_t_s) <= self.laps:
                self._distance_m += float(np.hypot(*(ref - self._ref_prev)))
        self._ref_prev = ref
        wheels = np.column_stack(
            [
                x_m + c * self.wheels_base_m[:, 0] - s * self.wheels_base_m[:, 1],
                y_m + s * self.wheels_base_m[:, 0] + c * self.wheels_base_m[:, 1],
            ]
        )
        out = self.wheels_out(wheels).any()
        if out and not self.state.out_now:
            self.state.oc += 1
        self.state.out_now = bool(out)

    def wheels_out(self, wheels_xy_m: np.ndarray) -> np.ndarray:
        """(4,) which wheel points lie beyond a boundary (left of the blue line, right of
        the yellow one)."""
        out = np.zeros(len(wheels_xy_m), dtype=bool)
        if len(self.blue_xy_m) >= 2:
            out |= side_of_polyline(wheels_xy_m, self.blue_xy_m, self.closed["blue"]) > 0
        if len(self.yellow_xy_m) >= 2:
            out |= side_of_polyline(wheels_xy_m, self.yellow_xy_m, self.closed["yellow"]) < 0
        return out

    @property
    def complete(self) -> bool:
        """All laps driven (the line crossed ``laps + 1`` times)."""
        return len(self.state.crossings_t_s) > self.laps

    def metrics(self, doo: int) -> dict[str, Any]:
        """The event's figures; ``doo`` the cones down or out (the referee's hits)."""
        return event_metrics(self.drive, self.laps, self.state, doo, self._distance_m)


#: the class (the track tag) of each FS cone kind
TAG_OF_KIND = {
    "fs_small_blue": "blue",
    "fs_small_yellow": "yellow",
    "fs_small_orange": "orange",
    "fs_large_orange": "big_orange",
}


def map_class_figures(
    truth_index: list[int], map_classes: list[str | None], kinds: list[str]
) -> dict[str, int]:
    """How many mapped cones carry a class other than their true cone's
    (``map_class_errors``) or none (``map_class_unknown``); false cones are not counted."""
    errors = unknown = 0
    for i, name in zip(truth_index, map_classes, strict=False):
        if i < 0:
            continue
        if name is None:
            unknown += 1
        elif name != TAG_OF_KIND.get(kinds[i]):
            errors += 1
    return {"map_class_errors": errors, "map_class_unknown": unknown}


def _line(big_xy: np.ndarray, drive: str) -> np.ndarray:
    """(2, 2) the line between the middle of the large orange cones on the left (y > 0
    in ``map``) and of those on the right."""
    left, right = big_xy[big_xy[:, 1] > 0], big_xy[big_xy[:, 1] <= 0]
    if not len(left) or not len(right):
        raise ValueError(f"{drive}: no large orange cones on both sides of the line")
    return np.array([left.mean(axis=0), right.mean(axis=0)])


def _closes(line_xy: np.ndarray) -> bool:
    """A loop: the line's last cone is within three median spacings (at least 12 m) of
    its first, and the line is at least four times longer than that gap."""
    if len(line_xy) < 4:
        return False
    steps = np.hypot(*np.diff(line_xy, axis=0).T)
    gap = float(np.hypot(*(line_xy[-1] - line_xy[0])))
    return gap < max(12.0, 3.0 * float(np.median(steps))) and steps.sum() > 4.0 * gap


def event_metrics(
    drive: str, laps: int, state: EventState, doo: int, distance_m: float = 0.0
) -> dict[str, Any]:
    """The FS figures from the line crossings, OC count and DOO count.

    ``lap_times_s``: the time between consecutive crossings, at most ``laps``;
    ``penalised_time_s``: their sum + 2 s per DOO + 10 s per OC when all laps were
    driven, else ``None``; ``mean_speed_mps``: the distance of the timed laps over
    their time.
    """
    t = state.crossings_t_s
    lap_times = [round(b - a, 4) for a, b in zip(t[:-1], t[1:], strict=True)][:laps]
    done = len(lap_times) >= laps
    total = float(sum(lap_times))
    penalised = total + DOO_PENALTY_S * doo + OC_PENALTY_S * state.oc if done else None
    return {
        "event": drive,
        "laps_required": laps,
        "laps_completed": len(lap_times),
        "lap_times_s": lap_times,
        "line_crossings_t_s": [round(x, 4) for x in t],
        "event_time_s": total if done else None,
        "doo": int(doo),
        "oc": int(state.oc),
        "penalised_time_s": penalised,
        "mean_speed_mps": distance_m / total if total > 0 else None,
        "event_success": bool(done and doo == 0 and state.oc == 0),
    }
