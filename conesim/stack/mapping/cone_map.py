"""Global 2D cone map: first detection wins.

Source: the reference thesis, section "Gridmap"
(``shared/reference/cone_detection_thesis.tex``). A classified cone's position in
``base`` is combined with the vehicle pose to give its position in the global frame
``map`` (the vehicle's start pose). The LiDAR is precise enough that the *first*
detected position of a cone is kept and every later measurement of the same cone (any
candidate within ``association_radius_m`` of a mapped cone) is dropped; no statistical
position estimate is made.

A cone that is hit and dragged moves away from its mapped position; with
``follow_moved_cones`` a detection within ``association_radius_m`` of where a mapped cone
was *last seen* is that cone too (the map keeps the first position, the last seen one
follows the cone), so a dragged cone is not mapped again every metre. Off by default:
the thesis' map, bit for bit (a drifting pose estimate also moves a cone's detections
away from its first position; following them would hide the ghost cones the thesis saw).

Cone classes (Formula Student colours, :data:`~conesim.msgs.CONE_CLASSES`): every
detection that carries a class votes for it with its probability, on the mapped cone it
associates with (the nearest within ``association_radius_m``); a cone's class is the one
with the most evidence (ties: the class of its first detection), so one misread frame
does not fix a cone's colour for the run. Detections without a class (the thesis' binary
detector) vote for nothing: the map is the thesis' one, positions and all.

The map is stored as a list of cone positions; :meth:`ConeMap.grid` renders a raster
"gridmap" view of it for visualisation and for consumers that want cells.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from conesim.msgs import CONE_CLASSES, ConeDetection, Pose2D


class ConeMapConfig(BaseModel):
    """Configuration of the global cone map.

    Attributes:
        association_radius_m: a detection closer than this (m, in ``map``) to a mapped
            cone, or to an earlier new cone of the same batch, is the same cone.
        grid_resolution_m: cell edge (m) of the raster view returned by ``grid``.
        follow_moved_cones: also associate with each cone's last seen position.
    """

    model_config = ConfigDict(extra="forbid")

    association_radius_m: float = Field(1.0, ge=0.0, le=10.0)
    grid_resolution_m: float = Field(0.1, gt=0.0, le=5.0)
    follow_moved_cones: bool = False


_CLASS_INDEX = {c: k for k, c in enumerate(CONE_CLASSES)}


def transform_detections(pose: Pose2D, xy_base_m: np.ndarray) -> np.ndarray:
    """Transforms detected cone positions from ``base`` to ``map``.

    Args:
        pose: pose of ``base`` in ``map`` when the cones were detected.
        xy_base_m: (N, 2) cone base centres in ``base`` (m).

    Returns:
        (N, 2) float64 cone positions in ``map`` (m).
    """
    return pose.transform_to_map(np.asarray(xy_base_m, dtype=np.float64).reshape(-1, 2))


def _detections_to_map(pose: Pose2D, detections: Sequence[ConeDetection]) -> np.ndarray:
    """(N, 2) the detections' positions in ``map``: :func:`transform_detections` on
    floats for a batch's few cones (the same element-wise operations in the same order,
    so the same numbers, without numpy's cost per call)."""
    c, s = float(np.cos(pose.yaw_rad)), float(np.sin(pose.yaw_rad))
    x, y = float(pose.x_m), float(pose.y_m)
    rows = []
    for d in detections:
        bx, by = float(d.xy_base_m[0]), float(d.xy_base_m[1])
        rows.append((x + c * bx - s * by, y + s * bx + c * by))
    return np.array(rows, dtype=np.float64).reshape(-1, 2)


def detection_classes(detections: Sequence[ConeDetection]) -> np.ndarray:
    """(N,) int64 index of each detection's class in :data:`~conesim.msgs.CONE_CLASSES`,
    -1 for a detection without one."""
    index = _CLASS_INDEX
    return np.array([index.get(d.cone_class, -1) for d in detections], dtype=np.int64)


def _any_classed(detections: Sequence[ConeDetection]) -> bool:
    """Whether a detection carries a class of :data:`~conesim.msgs.CONE_CLASSES` (one
    that votes)."""
    return any(d.cone_class in _CLASS_INDEX for d in detections)


def associate_new(
    cones_xy_map_m: np.ndarray, candidates_xy_map_m: np.ndarray, radius_m: float
) -> np.ndarray:
    """Decides which candidates are new cones (first detection wins).

    A candidate is new if it lies farther than ``radius_m`` from every mapped cone and
    from every earlier candidate of the same batch that was itself found new. Later
    candidates within the radius are dropped, as the thesis keeps the first position.

    Args:
        cones_xy_map_m: (M, 2) mapped cones in ``map`` (m); M may be 0.
        candidates_xy_map_m: (N, 2) candidate cones in ``map`` (m), in detection order.
        radius_m: association radius (m).

    Returns:
        (N,) bool mask, True where the candidate is a new cone.
    """
    mapped = np.asarray(cones_xy_map_m, dtype=np.float64).reshape(-1, 2)
    candidates = np.asarray(candidates_xy_map_m, dtype=np.float64).reshape(-1, 2)
    if len(mapped) and len(candidates):
        # Against the map at once (the usual case: every candidate a known cone) ...
        rel = candidates[:, None, :] - mapped[None, :, :]
        is_new = np.hypot(rel[..., 0], rel[..., 1]).min(axis=1) > radius_m
    else:
        is_new = np.ones(len(candidates), dtype=bool)
    # ... then the rest in detection order against the batch's earlier new cones.
    accepted: list[np.ndarray] = []
    for i in np.flatnonzero(is_new).tolist():
        xy = candidates[i]
        if accepted and np.min(np.hypot(*(np.array(accepted) - xy).T)) <= radius_m:
            is_new[i] = False
        else:
            accepted.append(xy)
    return is_new


class ConeMap:
    """The global cone map: cone positions in ``map`` with when and how far first seen.

    Cones are only ever appended, so a cone's index is stable for the whole run.

    Args:
        config: map configuration.
    """

    def __init__(self, config: ConeMapConfig | None = None) -> None:
        self.config = config if config is not None else ConeMapConfig()
        self._xy_map_m = np.zeros((0, 2), dtype=np.float64)
        self._first_seen_t_s = np.zeros(0, dtype=np.float64)
        self._first_range_m = np.zeros(0, dtype=np.float64)
        self._last_added_from = np.zeros(0, dtype=np.int64)
        self._last_seen_xy_map_m = np.zeros((0, 2), dtype=np.float64)
        self._votes = np.zeros((0, len(CONE_CLASSES)), dtype=np.float64)
        self._first_class = np.zeros(0, dtype=np.int64)
        #: the last :meth:`add` changed the class of a cone mapped before it
        self.classes_changed = False

    def __len__(self) -> int:
        return len(self._xy_map_m)

    def add(self, pose: Pose2D, detections: Sequence[ConeDetection]) -> np.ndarray:
        """Adds the new cones among ``detections`` seen from ``pose``.

        Args:
            pose: pose of ``base`` in ``map`` at detection time.
            detections: classified cones; ``xy_base_m`` in ``base`` (m).

        Returns:
            (K,) int64 map indices of the cones added by this call.
        """
        none = np.zeros(0, dtype=np.int64)
        self._last_added_from = none
        self.classes_changed = False
        if len(detections) == 0:
            return none
        xy_map_m = _detections_to_map(pose, detections)
        radius_m = self.config.association_radius_m
        is_new = associate_new(self._xy_map_m, xy_map_m, radius_m)
        if self.config.follow_moved_cones and len(self._xy_map_m):
            is_new &= associate_new(self._last_seen_xy_map_m, xy_map_m, radius_m)
            self._follow(xy_map_m[~is_new])
        new = np.flatnonzero(is_new)
        if len(new) == 0:  # the usual case: every detection a known cone
            if _any_classed(detections):  # (no class: no vote, nothing to do)
                self._vote(xy_map_m, detection_classes(detections), detections, is_new)
            return none
        classes = detection_classes(detections)
        first_index = len(self._xy_map_m)
        self._last_added_from = new
        self._xy_map_m = np.vstack([self._xy_map_m, xy_map_m[new]])
        self._last_seen_xy_map_m = np.vstack([self._last_seen_xy_map_m, xy_map_m[new]])
        self._first_seen_t_s = np.concatenate(
            [self._first_seen_t_s, [float(detections[i].t_s) for i in new]]
        )
        self._first_range_m = np.concatenate(
            [self._first_range_m, [float(detections[i].range_m) for i in new]]
        )
        self._votes = np.vstack([self._votes, np.zeros((len(new), len(CONE_CLASSES)))])
        self._first_class = np.concatenate([self._first_class, classes[new]])
        self._vote(xy_map_m, classes, detections, is_new, first_index)
        return np.arange(first_index, first_index + len(new), dtype=np.int64)

    def _vote(
        self,
        xy_map_m: np.ndarray,
        classes: np.ndarray,
        detections: Sequence[ConeDetection],
        is_new: np.ndarray,
        first_new: int | None = None,
    ) -> None:
        """Adds each classed detection's probability to the votes of its cone: a new
        cone's own row, a known one's nearest mapped cone within the radius."""
        voting = np.flatnonzero(classes >= 0)
        if len(voting) == 0:
            return
        old = self._n_old(first_new)
        before = self.cone_classes[:old]
        cone = np.full(len(detections), -1, dtype=np.int64)
        if first_new is not None:
            cone[np.flatnonzero(is_new)] = np.arange(first_new, len(self._xy_map_m))
        known = voting[~is_new[voting]]
        if len(known):
            rel = xy_map_m[known, None, :] - self._xy_map_m[None, :, :]
            d = np.hypot(rel[..., 0], rel[..., 1])
            nearest = d.argmin(axis=1)
            ok = d[np.arange(len(known)), nearest] <= self.config.association_radius_m
            cone[known[ok]] = nearest[ok]
        for i in voting[cone[voting] >= 0].tolist():
            self._votes[cone[i], classes[i]] += float(detections[i].class_prob)
        self.classes_changed = bool(np.any(self.cone_classes[:old] != before))

    def _n_old(self, first_new: int | None) -> int:
        return len(self._xy_map_m) if first_new is None else first_new

    @property
    def class_votes(self) -> np.ndarray:
        """(M, C) the summed class probabilities each cone's detections gave, columns in
        the order of :data:`~conesim.msgs.CONE_CLASSES`."""
        return self._votes.copy()

    @property
    def cone_classes(self) -> np.ndarray:
        """(M,) int64 each cone's class: an index into :data:`~conesim.msgs.CONE_CLASSES`
        with the most evidence (ties: the first detection's class), -1 when no detection
        of it had a class."""
        if len(self._votes) == 0:
            return np.zeros(0, dtype=np.int64)
        top = self._votes.max(axis=1)
        best = self._votes.argmax(axis=1)
        first = self._first_class
        rows = np.arange(len(first))
        keep_first = (first >= 0) & (self._votes[rows, np.maximum(first, 0)] >= top)
        best = np.where(keep_first, first, best)
        return np.where(top > 0.0, best, np.where(first >= 0, first, -1)).astype(np.int64)

    @property
    def cone_class_names(self) -> list[str | None]:
        """Each cone's class name (:attr:`cone_classes`), ``None`` when unknown."""
        return [CONE_CLASSES[k] if k >= 0 else None for k in self.cone_classes.tolist()]

    def _follow(self, known_xy_map_m: np.ndarray) -> None:
        """Moves each mapped cone's last seen position to the known detection nearest
        to it (nearer than the association radius to its first or last position)."""
        if len(known_xy_map_m) == 0:
            return
        first = self._xy_map_m[:, None, :] - known_xy_map_m[None, :, :]
        last = self._last_seen_xy_map_m[:, None, :] - known_xy_map_m[None, :, :]
        d = np.minimum(np.hypot(first[..., 0], first[..., 1]), np.hypot(last[..., 0], last[..., 1]))
        nearest = d.argmin(axis=1)
        seen = d[np.arange(len(d)), nearest] <= self.config.association_radius_m
        self._last_seen_xy_map_m[seen] = known_xy_map_m[nearest[seen]]

    @property
    def last_seen_xy_map_m(self) -> np.ndarray:
        """(M, 2) where each cone was last seen in ``map`` (m); the first position
        unless ``follow_moved_cones``."""
        return self._last_seen_xy_map_m.copy()

    @property
    def last_added_from(self) -> np.ndarray:
        """(K,) indices into the last :meth:`add` call's detections of the cones it added,
        in the order of the returned map indices."""
        return self._last_added_from.copy()

    @property
    def cones_xy_map_m(self) -> np.ndarray:
        """(M, 2) copy of the mapped cone positions in ``map`` (m)."""
        return self._xy_map_m.copy()

    @property
    def first_seen_t_s(self) -> np.ndarray:
        """(M,) time stamp (s) of the detection that created each cone."""
        return self._first_seen_t_s.copy()

    @property
    def first_range_m(self) -> np.ndarray:
        """(M,) ``range_m`` of the detection that created each cone (m)."""
        return self._first_range_m.copy()

    def grid(
        self, origin_xy_m: np.ndarray | Sequence[float], size_xy_m: np.ndarray | Sequence[float]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Renders the map as a raster occupancy grid.

        Cell ``[row, col]`` covers ``x`` in ``[ox + col * r, ox + (col + 1) * r)`` and
        ``y`` in ``[oy + row * r, oy + (row + 1) * r)`` of ``map``, with
        ``r = grid_resolution_m`` and ``(ox, oy) = origin_xy_m``: the row is the y index,
        the column the x index, row 0 at the smallest y. Cones outside the window are
        left out.

        Args:
            origin_xy_m: (2,) corner of cell ``[0, 0]`` (smallest x and y) in ``map`` (m).
            size_xy_m: (2,) window extent along x and y (m); rounded up to whole cells.

        Returns:
            ``(raster, origin_xy_m)``: a (rows, cols) uint8 array, 1 in every cell
            holding a cone and 0 elsewhere, and the (2,) float64 origin used.
        """
        origin = np.asarray(origin_xy_m, dtype=np.float64).reshape(2)
        size = np.asarray(size_xy_m, dtype=np.float64).reshape(2)
        res_m = self.config.grid_resolution_m
        n_cols, n_rows = (int(n) for n in np.maximum(np.ceil(size / res_m - 1e-9), 0))
        raster = np.zeros((n_rows, n_cols), dtype=np.uint8)
        cells = np.floor((self._xy_map_m - origin) / res_m).astype(np.int64)
        inside = (
            (cells[:, 0] >= 0)
            & (cells[:, 0] < n_cols)
            & (cells[:, 1] >= 0)
            & (cells[:, 1] < n_rows)
        )
        raster[cells[inside, 1], cells[inside, 0]] = 1
        return raster, origin
