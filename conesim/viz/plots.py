"""``camera.png`` and ``timeline.png`` (matplotlib, Agg, headless).

:class:`PlotRecorder` is a loop observer: per control period it notes the detections
and the perception stage's candidate counts (for the timeline), and keeps the physics
state (``qpos``) of the moment with the most cones in view, near enough to be large in
the image, with the perception debug of that moment. After the run,
:meth:`PlotRecorder.camera_png` renders that state from the car's ``front_camera`` into a
scratch ``MjData`` (never the loop's, never the sensor camera, whose noise stream the run
owns) and draws, like the thesis' detection figures, the candidate boxes with their
classifier scores (green accepted, red rejected), or, without a perception stage, the
true cones' projected boxes (the ground-truth detector's view).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib
import mujoco
import numpy as np

from conesim import metrics
from sim.sensors.camera import CAMERA_NAME, camera_pose, intrinsics, project_points
from sim.world import cone_radius_m

if TYPE_CHECKING:
    from conesim.stack.perception.pipeline import PerceptionDebug

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

NEAR_M, FAR_M = 4.0, 20.0  # cones count as "in view" for the snapshot between these ranges
MIN_DEPTH_M = 0.05  # a box is drawn only if all its points are this far in front of the camera


@dataclass(frozen=True)
class _Candidates:
    """The perception stage's candidate boxes of one scan (copies)."""

    boxes_px: np.ndarray  # (N, 4) u0, v0, u1, v1 in the sensor camera's full image
    scores: np.ndarray  # (N,) classifier scores
    accepted: np.ndarray  # (N,) bool

    @classmethod
    def of(cls, dbg: PerceptionDebug) -> _Candidates:
        boxes = np.array(dbg.boxes_px, dtype=float).reshape(-1, 4)
        return cls(boxes, np.array(dbg.scores, dtype=float), np.array(dbg.accepted, bool))


@dataclass
class _Snapshot:
    qpos: np.ndarray
    t_s: float
    score: float
    candidates: _Candidates | None


@dataclass
class _Timeline:
    t_s: list[float] = field(default_factory=list)
    detections: list[int] = field(default_factory=list)
    candidates: list[float] = field(default_factory=list)
    accepted: list[float] = field(default_factory=list)


def cone_boxes_px(K, T_world_from_cam, cones_xyz, radius_m, height_m) -> np.ndarray:
    """(N, 4) u0, v0, u1, v1 image boxes of upright cones (bounding cylinders); NaN rows
    for cones behind the camera."""
    out = np.full((len(cones_xyz), 4), np.nan)
    ang = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    for i, (c, r, h) in enumerate(zip(cones_xyz, radius_m, height_m, strict=True)):
        ring = np.column_stack([r * np.cos(ang), r * np.sin(ang), np.zeros_like(ang)])
        pts = np.vstack([ring, ring + [0, 0, h]]) + [c[0], c[1], 0.0]
        uv, depth_m = project_points(K, T_world_from_cam, pts)
        if (depth_m > MIN_DEPTH_M).all():
            out[i] = [*uv.min(axis=0), *uv.max(axis=0)]
    return out


def cone_heights_m(model: mujoco.MjModel, cone_body_ids: np.ndarray) -> np.ndarray:
    """(N,) each cone's height from its geoms' bounding boxes."""
    out = np.zeros(len(cone_body_ids))
    for i, b in enumerate(cone_body_ids):
        g = np.flatnonzero(model.geom_bodyid == b)
        out[i] = (model.geom_pos[g, 2] + model.geom_aabb[g, 2] + model.geom_aabb[g, 5]).max()
    return out


class PlotRecorder:
    """Loop observer collecting what ``camera.png`` and ``timeline.png`` need."""

    def __init__(self) -> None:
        self.timeline = _Timeline()
        self.snapshot: _Snapshot | None = None
        self._last_debug_t: float | None = None

    def __call__(self, loop) -> None:
        tl = self.timeline
        detections = loop.autonomy.last_detections
        tl.t_s.append(float(loop.world.data.time))
        tl.detections.append(len(detections))
        dbg = loop.autonomy.perception_debug
        if dbg is not None:
            tl.candidates.append(float(len(dbg.accepted)))
            tl.accepted.append(float(np.sum(dbg.accepted)))
        else:
            tl.candidates.append(np.nan)
            tl.accepted.append(np.nan)
        self._maybe_snapshot(loop, dbg)

    def _maybe_snapshot(self, loop, dbg: PerceptionDebug | None) -> None:
        if dbg is not None:
            fresh = dbg.t_s != self._last_debug_t
            self._last_debug_t = dbg.t_s
            if not fresh:
                return
            xyz = np.asarray(dbg.candidates_xyz_lidar_m).reshape(-1, 3)
            r = np.linalg.norm(xyz[:, :2], axis=1)[np.asarray(dbg.accepted, bool)]
        else:
            r = np.array([d.range_m for d in loop.autonomy.last_detections])
        # Cones in range count 1 each, plus up to 1 the closer they are.
        r = r[(r > NEAR_M) & (r < FAR_M)]
        n = float(np.sum(1.0 + (FAR_M - r) / FAR_M))
        if n > 0 and (self.snapshot is None or n > self.snapshot.score):
            d = loop.world.data
            cands = _Candidates.of(dbg) if dbg is not None else None
            self.snapshot = _Snapshot(d.qpos.copy(), float(d.time), n, cands)

    # -- camera.png --------------------------------------------------------------
    def camera_png(self, loop, out_path: Path | str, width_px: int = 960) -> Path | None:
        """Renders the snapshot and draws the boxes; None if nothing was in view."""
        snap = self.snapshot
        if snap is None:
            return None
        m, w = loop.world.model, loop.world
        cam = loop.camera  # None without sensors: the default 1920 x 1080 image
        full_w = cam.width_px if cam is not None else 1920
        full_h = cam.height_px if cam is not None else 1080
        height_px = round(width_px * full_h / full_w)
        scale = width_px / full_w
        cam_id = m.camera(CAMERA_NAME).id
        K = intrinsics(width_px, height_px, math.radians(float(m.cam_fovy[cam_id])))
        m = copy.deepcopy(m)  # a framebuffer big enough, without touching the run's model
        m.vis.global_.offwidth = max(m.vis.global_.offwidth, width_px)
        m.vis.global_.offheight = max(m.vis.global_.offheight, height_px)
        data = mujoco.MjData(m)
        data.qpos[:] = snap.qpos
        mujoco.mj_forward(m, data)
        with mujoco.Renderer(m, height_px, width_px) as r:
            r.update_scene(data, camera=cam_id)
            rgb = r.render().copy()
        fig, ax = plt.subplots(figsize=(width_px / 100, height_px / 100 + 0.5), dpi=100)
        ax.imshow(rgb)
        if snap.candidates is not None:
            title = self._draw_candidates(ax, snap.candidates, scale)
        else:
            T = camera_pose(data, cam_id)
            xyz = data.xpos[w.cone_body_ids]
            radius = cone_radius_m(w)
            boxes = cone_boxes_px(K, T, xyz, radius, cone_heights_m(m, w.cone_body_ids))
            dist = np.linalg.norm(xyz[:, :2] - data.site_xpos[w.camera_site_id][:2], axis=1)
            for b, dd in zip(boxes, dist, strict=True):
                if np.isfinite(b).all() and b[2] > 0 and b[0] < width_px and b[3] > 0:
                    _box(ax, b, "lime", f"cone {dd:.1f} m")
            title = "true cones projected (ground-truth detector; no perception stage)"
        ax.set_title(f"front camera at t = {snap.t_s:.2f} s: {title}", fontsize=9)
        ax.set_xlim(0, width_px)
        ax.set_ylim(height_px, 0)
        ax.axis("off")
        fig.tight_layout()
        return _save(fig, out_path)

    @staticmethod
    def _draw_candidates(ax, cands: _Candidates, scale: float) -> str:
        for b, s, a in zip(cands.boxes_px * scale, cands.scores, cands.accepted, strict=False):
            _box(ax, b, "lime" if a else "red", f"{s:.2f}")
        n, n_acc = len(cands.boxes_px), int(cands.accepted.sum())
        return f"{n} LiDAR candidates, {n_acc} classified as cones (score)"

    # -- timeline.png ------------------------------------------------------------
    def timeline_png(self, loop, out_path: Path | str) -> Path:
        """Speed, steering, lateral error / position error and detections over time."""
        log = loop.log
        t = np.asarray(log["t_s"])
        true = np.asarray(log["true_pose"]).reshape(-1, 3)
        est = np.asarray(log["est_pose"]).reshape(-1, 3)
        path = loop.autonomy.path.xy_map_m
        fig, axes = plt.subplots(4, 1, figsize=(10, 8), dpi=100, sharex=True)
        a = axes[0]
        a.plot(t, log["speed_mps"], label="speed (true)")
        a.plot(t, log["cmd_speed_mps"], "--", label="commanded")
        a.set_ylabel("speed [m/s]")
        a = axes[1]
        a.plot(t, np.degrees(log["steer_rad"]), label="steering (actuator)")
        a.plot(t, np.degrees(log["cmd_steer_rad"]), "--", label="commanded")
        a.set_ylabel("steering [deg]")
        a = axes[2]
        if len(path) >= 2 and len(t):
            a.plot(t, metrics.distance_to_polyline(est[:, :2], path), label="believed to path")
            a.plot(t, metrics.distance_to_polyline(true[:, :2], path), label="true to path")
        if len(t):
            err = np.hypot(*(est[:, :2] - true[:, :2]).T)
            a.plot(t, err, ":", color="k", label="estimate - truth")
        a.set_ylabel("lateral error [m]")
        a = axes[3]
        tl = self.timeline
        a.step(tl.t_s, tl.detections, where="post", label="detections (last update)")
        if np.isfinite(tl.candidates).any():
            a.step(tl.t_s, tl.candidates, where="post", label="LiDAR candidates")
            a.step(tl.t_s, tl.accepted, where="post", label="accepted by classifier")
        a.set_ylabel("count")
        a.set_xlabel("time [s]")
        for a in axes:
            a.grid(True, alpha=0.3)
            a.legend(loc="upper right", fontsize=7)
        m = loop.scenario
        axes[0].set_title(f"{m.name} seed {loop.seed}: timeline")
        fig.tight_layout()
        return _save(fig, out_path)


def _box(ax, b, colour: str, label: str) -> None:
    u0, v0, u1, v1 = b
    ax.add_patch(Rectangle((u0, v0), u1 - u0, v1 - v0, fill=False, ec=colour, lw=1.5))
    ax.text(
        u0,
        v0 - 3,
        label,
        color=colour,
        fontsize=7,
        va="bottom",
        bbox={"facecolor": "black", "alpha": 0.5, "pad": 1, "lw": 0},
    )


def _save(fig, out_path: Path | str) -> Path:
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out


__all__ = ["PlotRecorder", "cone_boxes_px", "cone_heights_m"]
