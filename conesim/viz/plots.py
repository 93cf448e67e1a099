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

import matplotlib
import mujoco
import numpy as np

from conesim import metrics

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

CAMERA_NAME = "front_camera"
NEAR_M, FAR_M = 4.0, 20.0  # cones count as "in view" for the snapshot between these ranges
_MJ_FROM_OPTICAL = np.diag([1.0, -1.0, -1.0])


@dataclass
class _Snapshot:
    qpos: np.ndarray
    t_s: float
    score: float
    debug: dict | None


@dataclass
class _Timeline:
    t_s: list[float] = field(default_factory=list)
    detections: list[int] = field(default_factory=list)
    candidates: list[float] = field(default_factory=list)
    accepted: list[float] = field(default_factory=list)


def intrinsics(width_px: int, height_px: int, fovy_rad: float) -> np.ndarray:
    """Square-pixel pinhole K of a centred MuJoCo camera of vertical field ``fovy``."""
    f = 0.5 * height_px / math.tan(0.5 * fovy_rad)
    return np.array([[f, 0.0, (width_px - 1) / 2.0], [0.0, f, (height_px - 1) / 2.0], [0, 0, 1]])


def camera_pose(model: mujoco.MjModel, data: mujoco.MjData, cam_id: int) -> np.ndarray:
    """4x4 ``T_world_from_optical`` (optical: x right, y down, z forward)."""
    T = np.eye(4)
    T[:3, :3] = data.cam_xmat[cam_id].reshape(3, 3) @ _MJ_FROM_OPTICAL
    T[:3, 3] = data.cam_xpos[cam_id]
    return T


def project(K: np.ndarray, T_world_from_cam: np.ndarray, xyz_world: np.ndarray) -> np.ndarray:
    """(N, 3) world points -> (N, 2) pixels; points behind the camera give NaN."""
    T = np.linalg.inv(T_world_from_cam)
    p = np.asarray(xyz_world, dtype=np.float64).reshape(-1, 3) @ T[:3, :3].T + T[:3, 3]
    z = np.where(p[:, 2] > 0.05, p[:, 2], np.nan)
    return (p @ K.T)[:, :2] / z[:, None]


def cone_boxes_px(K, T_world_from_cam, cones_xyz, radius_m, height_m) -> np.ndarray:
    """(N, 4) u0, v0, u1, v1 image boxes of upright cones (bounding cylinders); NaN rows
    for cones behind the camera."""
    out = np.full((len(cones_xyz), 4), np.nan)
    ang = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    for i, (c, r, h) in enumerate(zip(cones_xyz, radius_m, height_m, strict=True)):
        ring = np.column_stack([r * np.cos(ang), r * np.sin(ang), np.zeros_like(ang)])
        pts = np.vstack([ring, ring + [0, 0, h]]) + [c[0], c[1], 0.0]
        uv = project(K, T_world_from_cam, pts)
        if np.isfinite(uv).all():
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
        tl.t_s.append(float(loop.world.data.time))
        tl.detections.append(len(loop.last_detections))
        dbg = getattr(loop, "perception_debug", None)
        dbg = dbg if isinstance(dbg, dict) and "accepted" in dbg else None
        if dbg is not None:
            acc = np.asarray(dbg["accepted"], bool)
            tl.candidates.append(float(len(acc)))
            tl.accepted.append(float(acc.sum()))
        else:
            tl.candidates.append(np.nan)
            tl.accepted.append(np.nan)
        self._maybe_snapshot(loop, dbg)

    def _maybe_snapshot(self, loop, dbg: dict | None) -> None:
        if dbg is not None:
            fresh = dbg.get("t_s") != self._last_debug_t
            self._last_debug_t = dbg.get("t_s")
            if not fresh:
                return
            xyz = np.asarray(dbg.get("candidates_xyz_lidar_m")).reshape(-1, 3)
            r = np.linalg.norm(xyz[:, :2], axis=1)[np.asarray(dbg["accepted"], bool)]
        else:
            r = np.array([d.range_m for d in loop.last_detections])
        # Cones in range count 1 each, plus up to 1 the closer they are.
        r = r[(r > NEAR_M) & (r < FAR_M)]
        n = float(np.sum(1.0 + (FAR_M - r) / FAR_M))
        if n > 0 and (self.snapshot is None or n > self.snapshot.score):
            d = loop.world.data
            debug = {k: np.array(v, copy=True) for k, v in dbg.items()} if dbg else None
            self.snapshot = _Snapshot(d.qpos.copy(), float(d.time), n, debug)

    # -- camera.png --------------------------------------------------------------
    def camera_png(self, loop, out_path: Path | str, width_px: int = 960) -> Path | None:
        """Renders the snapshot and draws the boxes; None if nothing was in view."""
        snap = self.snapshot
        if snap is None:
            return None
        m, w = loop.world.model, loop.world
        cam = getattr(loop, "camera", None)
        full_w = int(getattr(cam, "width_px", 1920))
        full_h = int(getattr(cam, "height_px", 1080))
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
        if snap.debug is not None:
            title = self._draw_debug(ax, snap.debug, scale)
        else:
            T = camera_pose(m, data, cam_id)
            xyz = data.xpos[w.cone_body_ids]
            radius = np.array([_cone_radius(m, b) for b in w.cone_body_ids])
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
    def _draw_debug(ax, dbg: dict, scale: float) -> str:
        boxes = np.asarray(dbg.get("boxes_px", np.zeros((0, 4))), dtype=float).reshape(-1, 4)
        scores = np.asarray(dbg.get("scores", np.full(len(boxes), np.nan)), dtype=float)
        acc = np.asarray(dbg.get("accepted", np.zeros(len(boxes), bool)), bool)
        for b, s, a in zip(boxes * scale, scores, acc, strict=False):
            _box(ax, b, "lime" if a else "red", f"{s:.2f}")
        return f"{len(boxes)} LiDAR candidates, {int(acc.sum())} classified as cones (score)"

    # -- timeline.png ------------------------------------------------------------
    def timeline_png(self, loop, out_path: Path | str) -> Path:
        """Speed, steering, lateral error / position error and detections over time."""
        log = loop.log
        t = np.asarray(log["t_s"])
        true = np.asarray(log["true_pose"]).reshape(-1, 3)
        est = np.asarray(log["est_pose"]).reshape(-1, 3)
        path = loop.path.xy_map_m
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


def _cone_radius(model: mujoco.MjModel, b: int) -> float:
    g = np.flatnonzero(model.geom_bodyid == b)
    return float(
        (np.abs(model.geom_pos[g, :2]).max(axis=1) + model.geom_aabb[g, 3:5].max(axis=1)).max()
    )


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


__all__ = ["PlotRecorder", "cone_boxes_px", "intrinsics", "project"]
