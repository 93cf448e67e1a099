"""Sensor speed on ``busy_street``: VLP-16 scans and camera frames.

Run: ``MUJOCO_GL=egl python benchmarks/sensors.py`` (single process; the LiDAR is
single-threaded; ``taskset -c 1`` pins it to one core). Prints a table. The embree
backend's rows time its whole scan (casts, sensor model, labels) of a settled world; the
mujoco backend's rows compare with bare casts, side by side in the same run:
the model's overhead is the full scan (per-tick casts + intensity, noise, dropout,
labels) against bare ``mj_multiRay`` calls of the same rays from the same pose, in the
same 50 per-tick batches, interleaved repeat by repeat.
"""

from __future__ import annotations

import os
import statistics
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

from conesim.rng import component_rng  # noqa: E402
from conesim.scenario import build_layout, load_scenario  # noqa: E402
from sim.sensors.camera import Camera, CameraConfig  # noqa: E402
from sim.sensors.lidar import REAL_POINTS_PER_S, LidarConfig, Vlp16  # noqa: E402
from sim.world import WORLD_GEOMGROUP, LightingConfig, World, build_world  # noqa: E402

REPEATS = 7


def _world(name: str, lighting: LightingConfig | None = None) -> World:
    scenario, path = load_scenario(name)
    layout = build_layout(scenario, path, component_rng(scenario.seed, "course"))
    return build_world(layout.cones, layout.props, lighting or scenario.lighting)


def _lidar_scan(lidar: Vlp16) -> float:
    t0 = time.perf_counter()
    for _ in range(lidar.ticks_per_scan):
        cloud = lidar.on_tick()
    assert cloud is not None
    return time.perf_counter() - t0


def _bare(world: World, lidar: Vlp16) -> float:
    m, d = world.model, world.data
    pos, R = lidar.pose_world()
    dirs = lidar._dirs_lidar @ R.T  # noqa: SLF001 - the same rays, world frame
    n = len(dirs)
    gid, dist, nrm = np.zeros(n, np.int32), np.zeros(n), np.zeros((n, 3))
    bounds = lidar._ray_bounds  # noqa: SLF001
    t0 = time.perf_counter()
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        mujoco.mj_multiRay(
            m, d, pos, dirs[a:b].reshape(-1), WORLD_GEOMGROUP, 1, world.chassis_body_id,
            gid[a:b], dist[a:b], nrm[a:b].reshape(-1), b - a, lidar.config.range_max_m,
        )  # fmt: skip
    return time.perf_counter() - t0


def bench_lidar(table: Table, scene: str) -> None:
    world = _world(scene)
    # the mujoco backend against its own bare casts; benchmarks/loop.py compares backends
    lidar = Vlp16(world, LidarConfig(backend="mujoco"), np.random.default_rng(0))
    _lidar_scan(lidar)
    scan, bare = [], []
    for _ in range(REPEATS):
        scan.append(_lidar_scan(lidar))
        bare.append(_bare(world, lidar))
    s, b = statistics.median(scan), statistics.median(bare)
    rays_per_s = lidar.n_rays / s
    table.add_row(
        f"VLP-16 10 Hz scan (mujoco backend), {scene} ({world.model.ngeom} geoms)",
        f"{1e3 * s:.1f} ms",
        f"{rays_per_s / 1e6:.2f} M rays/s; bare mj_multiRay {1e3 * b:.1f} ms; "
        f"overhead {100 * (s / b - 1):+.0f} %; {rays_per_s / REAL_POINTS_PER_S:.2f}x real",
    )


def _time(fn, repeats: int = 3) -> float:
    fn()
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return statistics.median(out)


def bench_camera(table: Table, scene: str) -> None:
    world = _world(scene)
    for w, h in ((640, 360), (1280, 720), (1920, 1080)):
        cam = Camera(world, CameraConfig(width_px=w, height_px=h), np.random.default_rng(0))

        def frame(cam=cam):
            world.data.time += 1e-3  # a new time stamp: no cached frame
            cam.render()

        table.add_row(f"camera frame {w}x{h}, {scene}", f"{1e3 * _time(frame):.0f} ms", "")
        if w == 1920:
            boxes = np.array([[940, 560, 1004, 624]])  # a 64 x 64 crop around the first cone

            def crop(cam=cam, boxes=boxes):
                world.data.time += 1e-3
                cam.windows(boxes)

            table.add_row(
                "camera 64x64 crop (direct, off-axis frustum)", f"{1e3 * _time(crop):.1f} ms", ""
            )
        cam.close()
    for shadows in (False, True):
        lit = _world(scene, LightingConfig(shadows=shadows, shadow_size_px=4096))
        cam = Camera(lit, CameraConfig(width_px=640, height_px=480), np.random.default_rng(0))

        def frame(cam=cam, lit=lit):
            lit.data.time += 1e-3
            cam.render()

        label = "on (4096 px map, no culling)" if shadows else "off"
        table.add_row(f"camera 640x480, shadows {label}", f"{1e3 * _time(frame):.0f} ms", "")
        cam.close()


def bench_lidar_embree(table: Table, scene: str) -> None:
    """The default (embree) backend's scan, one thread, of a world that has settled for
    2 s (the cones at rest and asleep, as in a run), the median of 40 scans."""
    world = _world(scene)
    mujoco.mj_step(world.model, world.data, 1000)
    lidar = Vlp16(world, LidarConfig(threads=1), np.random.default_rng(0))
    for _ in range(5):
        _lidar_scan(lidar)
    s = statistics.median(_lidar_scan(lidar) for _ in range(40))
    rays_per_s = lidar.n_rays / s
    table.add_row(
        f"VLP-16 10 Hz scan (embree backend, 1 thread), {scene}, settled",
        f"{1e3 * s:.2f} ms",
        f"{rays_per_s / 1e6:.2f} M rays/s; {rays_per_s / REAL_POINTS_PER_S:.1f}x real",
    )


def main() -> None:
    table = Table(title="conesim sensors (this machine, one process)")
    table.add_column("what")
    table.add_column("time", justify="right")
    table.add_column("notes")
    bench_lidar_embree(table, "busy_street")
    bench_lidar_embree(table, "slalom_10")
    bench_lidar(table, "busy_street")
    bench_lidar(table, "slalom_10")
    bench_camera(table, "busy_street")
    Console().print(table)


if __name__ == "__main__":
    main()
