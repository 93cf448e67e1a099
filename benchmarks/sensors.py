"""Sensor speed on ``busy_street``: VLP-16 scans and camera frames.

Run: ``MUJOCO_GL=egl python benchmarks/sensors.py`` (single process; the LiDAR is
single-threaded; ``taskset -c 1`` pins it to one core). Prints a table.
``--compare REV ... [--rounds 5] [--core 1]`` times only the embree scan rows, this
checkout against each REV (a temporary worktree), each code its own pinned process, in
turns. The embree
backend's rows time its whole scan (casts, sensor model, labels) of a settled world; the
mujoco backend's rows compare with bare casts, side by side in the same run:
the model's overhead is the full scan (per-tick casts + intensity, noise, dropout,
labels) against bare ``mj_multiRay`` calls of the same rays from the same pose, in the
same 50 per-tick batches, interleaved repeat by repeat.
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from revisions import UnknownRevision, checkouts, in_turn, repo_root, run_python  # noqa: E402
from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

from conesim.rng import component_rng  # noqa: E402
from conesim.scenario import build_layout, load_scenario  # noqa: E402
from sim.sensors.camera import Camera, CameraConfig  # noqa: E402
from sim.sensors.lidar import REAL_POINTS_PER_S, LidarConfig, Vlp16, ray_directions  # noqa: E402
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


def bench_frame_threads(table: Table, scene: str, rounds: int = 9) -> None:
    """1080p frames drawn in the calling thread and on two llvmpipe rasteriser threads
    (``frame_threads`` 0 / 2), in turns, the process allowed on every core for this row
    (it is pinned to one by ``taskset`` for the others)."""
    if not hasattr(os, "sched_setaffinity"):
        return
    pinned = os.sched_getaffinity(0)
    os.sched_setaffinity(0, range(os.cpu_count() or 1))
    try:
        world = _world(scene)
        cams = {
            n: Camera(world, CameraConfig(frame_threads=n), np.random.default_rng(0))
            for n in (0, 2)
        }
        times: dict[int, list[float]] = {0: [], 2: []}
        for r in range(rounds + 1):  # the first round warms up (the threads' context)
            for n in in_turn((2, 0), r):
                world.data.time += 1e-3
                t0 = time.perf_counter()
                cams[n].render()
                if r:
                    times[n].append(time.perf_counter() - t0)
        threaded = cams[2]._frame_gl_state is not None  # noqa: SLF001
        for cam in cams.values():
            cam.close()
    finally:
        os.sched_setaffinity(0, pinned)
    med = {n: 1e3 * statistics.median(t) for n, t in times.items()}
    note = f"in turns, {rounds} each, {os.cpu_count()} cores: {med[0] / med[2]:.2f}x"
    if not threaded:
        note = "no rasteriser threads here (not llvmpipe on EGL): both in-thread"
    table.add_row(
        f"camera frame 1920x1080, {scene}, in-thread / 2 rasteriser threads",
        f"{med[0]:.0f} / {med[2]:.0f} ms",
        note,
    )


def embree_scan_s(scene: str) -> float:
    """The default (embree) backend's scan, one thread, of a world that has settled for
    2 s (the cones at rest and asleep, as in a run): the median of 40 scans (s). Sent as
    source to other revisions' processes by ``--compare``: only APIs they have."""
    import statistics

    import mujoco
    import numpy as np

    from conesim.rng import component_rng
    from conesim.scenario import build_layout, load_scenario
    from sim.sensors.lidar import LidarConfig, Vlp16
    from sim.world import build_world

    sc, path = load_scenario(scene)
    layout = build_layout(sc, path, component_rng(sc.seed, "course"))
    world = build_world(layout.cones, layout.props, sc.lighting)
    mujoco.mj_step(world.model, world.data, 1000)
    lidar = Vlp16(world, LidarConfig(threads=1), np.random.default_rng(0))

    def scan() -> float:
        t0 = time.perf_counter()
        for _ in range(lidar.ticks_per_scan):
            lidar.on_tick()
        return time.perf_counter() - t0

    for _ in range(5):
        scan()
    return statistics.median(scan() for _ in range(40))


def bench_lidar_embree(table: Table, scene: str) -> None:
    """:func:`embree_scan_s` of ``scene`` as a row."""
    s = embree_scan_s(scene)
    rays_per_s = len(ray_directions(LidarConfig().rate_hz)[0]) / s
    table.add_row(
        f"VLP-16 10 Hz scan (embree backend, 1 thread), {scene}, settled",
        f"{1e3 * s:.2f} ms",
        f"{rays_per_s / 1e6:.2f} M rays/s; {rays_per_s / REAL_POINTS_PER_S:.1f}x real",
    )


_CHILD = """
import os, sys, time
os.environ.setdefault("MUJOCO_GL", "egl")
if {core} >= 0:
    os.sched_setaffinity(0, {{{core}}})
import conesim
assert conesim.__file__.startswith({root!r}), conesim.__file__
{source}
print(embree_scan_s({scene!r}))
"""


def compare(revs: list[str], rounds: int, core: int) -> int:
    """The embree scan rows of this checkout and of ``revs`` (temporary worktrees), each
    code in a process of its own pinned to ``core``, in turns (the order reversed every
    other round): one table, each code's milliseconds per round, median and ratio."""
    import inspect

    root = repo_root(HERE)
    scenes = ("busy_street", "slalom_10")
    try:
        with checkouts(root, revs) as trees:
            codes = [("this checkout", root), *trees]
            ms: dict = {(c, s): [] for c, _ in codes for s in scenes}
            for r in range(rounds):
                for scene in scenes:
                    for label, tree in in_turn(codes, r):
                        code = _CHILD.format(core=core, root=str(tree), scene=scene,
                                             source=inspect.getsource(embree_scan_s))  # fmt: skip
                        ms[label, scene].append(1e3 * float(run_python(tree, code)))
                print(f"round {r + 1} of {rounds}", flush=True)
    except UnknownRevision as e:
        print(f"sensors.py: unknown git revision {str(e)!r}", file=sys.stderr)
        return 2
    table = Table(title=f"embree scan, 1 thread, settled world, core {core}: ms, in turns")
    for col in ("scene", "code", "ms per round", "median", "this / it"):
        table.add_column(col, justify="right" if col in ("median", "this / it") else "left")
    for scene in scenes:
        ours = ms["this checkout", scene]
        for label, _ in codes:
            xs = ms[label, scene]
            ratio = statistics.median(o / x for o, x in zip(ours, xs, strict=True))
            table.add_row(scene, label, ", ".join(f"{x:.2f}" for x in xs),
                          f"{statistics.median(xs):.2f}", f"{ratio:.2f}")  # fmt: skip
    Console().print(table)
    return 0


def main() -> int:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--compare", nargs="+", metavar="REV", default=None,
                    help="only the embree scan rows, against these revisions")  # fmt: skip
    ap.add_argument("--rounds", type=int, default=5, help="with --compare")
    ap.add_argument("--core", type=int, default=1, help="with --compare: -1 for no pinning")
    args = ap.parse_args()
    if args.compare:
        return compare(args.compare, args.rounds, args.core)
    table = Table(title="conesim sensors (this machine, one process)")
    table.add_column("what")
    table.add_column("time", justify="right")
    table.add_column("notes")
    bench_lidar_embree(table, "busy_street")
    bench_lidar_embree(table, "slalom_10")
    bench_lidar(table, "busy_street")
    bench_lidar(table, "slalom_10")
    bench_camera(table, "busy_street")
    bench_frame_threads(table, "busy_street")
    Console().print(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
