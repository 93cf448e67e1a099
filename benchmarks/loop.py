"""Closed-loop speed per scenario: wall time per simulated second by stage, real-time
factor, and the LiDAR casters side by side.

    python benchmarks/loop.py [--scenarios slalom_10 busy_street] [--duration 10]
                              [--rounds 3] [--compare REV ...] [--json FILE]
                              [--no-loop | --no-lidar]

Each round runs every code (this checkout and each ``--compare`` revision, checked out
into a temporary ``git worktree`` as ``benchmarks/env_ab.py`` does) once per scenario, in
turns (in the given order in even rounds, reversed in odd ones), each run its own
process (``PYTHONPATH`` = that checkout) with the scenario's default full perception for
``--duration`` simulated seconds, after one short run of each (not counted: a fresh
checkout compiles its numba kernels). The machine's speed drifts
from one minute to the next, so the table reports each code's median of the rounds and
its median ratio to this checkout in the same round. Stages: ``lidar`` (the VLP-16's
slices and scan, inside physics), ``physics`` net of the LiDAR, and the stack's own
stages (``perception`` is candidates + crops + classifier).

The LiDAR rows (the same 28,800 rays of a 10 Hz scan from the start pose after 2 s of
settling, the cones at rest and asleep as in a run, the casters interleaved repeat by
repeat in one process: this checkout's in this process, or with ``--compare`` each code's
in a process of its own, the codes in turns for ``--rounds`` rounds): the project's scan
with each backend (casts + float64 hits + noise, intensity, dropout, labels; the embree
backend with its static cast on 2 threads, the default, and on 1), bare ``mj_multiRay``
(the 50 per-tick calls), and bare ``embreex`` casts of the triangles the embree backend
casts (embreex's own scenes and batch ``run``, one thread: the first hits of all the
rays, float32, without the float64 hits, the walk through the curved geoms' proxies or
the sensor model). CPU ms is the calling thread's: a 2-thread scan's second thread does
not show in it.
"""

from __future__ import annotations

import argparse
import inspect
import json
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from revisions import UnknownRevision, checkouts, in_turn, repo_root, run_python  # noqa: E402  (not a package)

REPEATS = 9
SETTLE_TICKS = 1000  # 2 s at 500 Hz


def measure_run(scenario: str, duration_s: float, overrides: dict) -> dict:
    """One closed loop in this process: wall seconds per simulated second by stage.
    Sent as source to child processes, so it uses only what older revisions have."""
    import time

    from conesim.loop import ClosedLoop
    from conesim.scenario import load_scenario

    sc, path = load_scenario(scenario)
    if overrides.get("lidar_backend"):
        lid = sc.sensors.lidar.model_copy(update={"backend": overrides["lidar_backend"]})
        sc = sc.model_copy(update={"sensors": sc.sensors.model_copy(update={"lidar": lid})})
    loop = ClosedLoop(sc, path)
    t0 = time.perf_counter()
    res = loop.run(duration_s=duration_s)
    wall = time.perf_counter() - t0
    sim = float(res.metrics["sim_time_s"])
    stages = {k: v / sim for k, v in loop.timing.total_s.items()}
    if "physics" in stages and "lidar" in stages:
        stages["physics"] -= stages["lidar"]  # the LiDAR's slices run inside physics
    return {"rtf": sim / wall, "wall_per_sim_s": wall / sim, "stages": stages}


_CHILD = """
import json, os, sys
os.environ.setdefault("MUJOCO_GL", "egl")
import conesim
assert conesim.__file__.startswith({root!r}), conesim.__file__
{source}
print(json.dumps(measure_run({scenario!r}, {duration!r}, {overrides!r})))
"""


def _child(root: Path, scenario: str, duration: float, overrides: dict) -> dict:
    code = _CHILD.format(
        root=str(root),
        source=inspect.getsource(measure_run),
        scenario=scenario,
        duration=duration,
        overrides=overrides,
    )
    return json.loads(run_python(root, code))


# -- the LiDAR rows ----------------------------------------------------------------------
_LIDAR_CHILD = """
import json, os, statistics, sys, time
os.environ.setdefault("MUJOCO_GL", "egl")
import conesim
assert conesim.__file__.startswith({root!r}), conesim.__file__
REPEATS, SETTLE_TICKS = {repeats!r}, {settle!r}
{source}
print(json.dumps(lidar_rows({scene!r})))
"""


def _lidar_child(root: Path, scene: str) -> dict[str, list[float]]:
    """:func:`lidar_rows` of the code in ``root``, in a process of its own."""
    code = _LIDAR_CHILD.format(
        root=str(root),
        repeats=REPEATS,
        settle=SETTLE_TICKS,
        source=inspect.getsource(embreex_scene) + "\n\n" + inspect.getsource(lidar_rows),
        scene=scene,
    )
    return json.loads(run_python(root, code))


def embreex_scene(tris):
    """An embreex scene of float32 triangles (T, 3, 3), committed."""
    import numpy as np
    from embreex import mesh_construction, rtcore_scene

    scene = rtcore_scene.EmbreeScene()
    mesh_construction.TriangleMesh(scene, np.ascontiguousarray(tris, dtype=np.float32))
    return scene


def lidar_rows(scene: str) -> dict[str, float]:
    """Median (wall, this thread's CPU) seconds of one 10 Hz scan's rays by each caster
    (see the module doc). On a loaded machine the CPU time is the steadier figure."""
    import mujoco
    import numpy as np

    from conesim.rng import component_rng
    from conesim.scenario import build_layout, load_scenario
    from sim.sensors.lidar import LidarConfig, Vlp16
    from sim.world import WORLD_GEOMGROUP, build_world

    sc, path = load_scenario(scene)
    layout = build_layout(sc, path, component_rng(sc.seed, "course"))
    world = build_world(layout.cones, layout.props, sc.lighting)
    m, d = world.model, world.data
    # 2 s of physics first, the car standing: the cones settle and fall asleep, as in a run
    # (awake, they would be checked for motion every tick; the scans are of a world at rest)
    mujoco.mj_step(m, d, SETTLE_TICKS)
    lidars = {(b, t): Vlp16(world, LidarConfig(backend=b, threads=t), np.random.default_rng(0))
              for b, t in (("embree", 2), ("embree", 1), ("mujoco", 1))}  # fmt: skip
    ref = lidars["mujoco", 1]
    pos, R = ref.pose_world()
    dirs = ref._dirs_lidar @ R.T  # noqa: SLF001 - the same rays, world frame
    n = len(dirs)
    gid, dist, nrm = np.zeros(n, np.int32), np.zeros(n), np.zeros((n, 3))
    bounds = ref._ray_bounds  # noqa: SLF001
    caster = lidars["embree", 1]._caster  # noqa: SLF001
    # embreex's own scenes of the same triangles, each cast with the output the backend
    # needs: the hit triangle of the flat geoms, the hit and its distance of the proxies
    # (the ground, which the backend casts analytically, among the flat triangles)
    scenes = [(embreex_scene(tris), out)
              for gs in (caster._static, caster._moving_set()) if gs is not None  # noqa: SLF001
              for tris, out in ((np.concatenate([gs.tris, gs.plane_tris]), None),
                                (gs.proxy_tris, 1)) if len(tris)]  # fmt: skip
    o32 = np.broadcast_to(pos, (n, 3)).astype(np.float32)
    d32 = dirs.astype(np.float32)

    def scan(lidar=None) -> None:
        for _ in range(lidar.ticks_per_scan):
            cloud = lidar.on_tick()
        assert cloud is not None

    def bare_mujoco() -> None:
        for a, b in zip(bounds[:-1], bounds[1:], strict=True):
            mujoco.mj_multiRay(
                m, d, pos, dirs[a:b].reshape(-1), WORLD_GEOMGROUP, 1, world.chassis_body_id,
                gid[a:b], dist[a:b], nrm[a:b].reshape(-1), b - a, ref.config.range_max_m,
            )  # fmt: skip

    def bare_embree() -> None:
        for s, out in scenes:
            s.run(o32, d32, output=out)

    fns = {
        "scan, embree backend, 2 threads": lambda: scan(lidars["embree", 2]),
        "scan, embree backend, 1 thread": lambda: scan(lidars["embree", 1]),
        "scan, mujoco backend": lambda: scan(lidars["mujoco", 1]),
        "bare mj_multiRay, 50 per-tick calls": bare_mujoco,
        "bare embreex casts (float32 first hits)": bare_embree,
    }
    wall: dict[str, list[float]] = {k: [] for k in fns}
    cpu: dict[str, list[float]] = {k: [] for k in fns}
    for fn in fns.values():
        fn()
    for _ in range(REPEATS):
        for k, fn in fns.items():
            t0, c0 = time.perf_counter(), time.thread_time()
            fn()
            cpu[k].append(time.thread_time() - c0)
            wall[k].append(time.perf_counter() - t0)
    return {k: (statistics.median(wall[k]), statistics.median(cpu[k])) for k in fns}


def loop_tables(results: dict, scenarios: list[str], rounds: int, duration_s: float,
                load: float) -> list:  # fmt: skip
    """One rich table per scenario, stages as rows and codes as columns (the codes are
    few, the stages many, so it fits 80 columns): wall ms per simulated s by stage, the
    real-time factor and its ratio to this checkout's in the same round."""
    from rich.table import Table

    tables = []
    for scenario in scenarios:
        t = Table(
            title=f"{scenario}: wall ms per simulated s",
            caption=f"median of {rounds} rounds of {duration_s:g} s runs, load {load:.1f}",
        )
        runs = {code: results[code][scenario] for code in results}
        stages = sorted({s for rs in runs.values() for r in rs for s in r["stages"]})
        t.add_column("stage")
        for code in runs:
            t.add_column(code, justify="right", no_wrap=True)
        ours = [r["rtf"] for r in runs["this checkout"]]
        for s in stages:
            t.add_row(s, *(
                f"{1e3 * statistics.median(r['stages'].get(s, 0.0) for r in rs):.0f}"
                for rs in runs.values()
            ))  # fmt: skip
        t.add_section()
        t.add_row("real-time factor", *(f"{statistics.median(r['rtf'] for r in rs):.2f}"
                                        for rs in runs.values()))  # fmt: skip
        t.add_row("RTF / this checkout's", *(
            f"{statistics.median(r['rtf'] / o for r, o in zip(rs, ours, strict=True)):.2f}"
            for rs in runs.values()
        ))  # fmt: skip
        tables.append(t)
    return tables


def lidar_tables(lidar: dict) -> list:
    """One rich table per scene: each caster's wall ms per scan (the median of the rounds)
    with its ratio to the bare embreex casts of the same run in brackets, per code, and
    this checkout's calling-thread CPU ms (the names wrap, the numbers do not)."""
    from rich.table import Table

    bare = "bare embreex casts (float32 first hits)"
    tables = []
    for scene in next(iter(lidar.values())):
        runs = {code: lidar[code][scene] for code in lidar}
        n = len(runs["this checkout"])
        t = Table(
            title=f"LiDAR, {scene}: one 10 Hz scan (28,800 rays), median of {REPEATS}",
            caption=(f"median of {n} rounds, the codes in turns; " if n > 1 else "")
            + "(x): the ratio to the bare embreex casts of the same run",
        )
        t.add_column("caster", ratio=1)
        t.add_column("wall ms (x)", justify="right", no_wrap=True)
        t.add_column("CPU ms", justify="right", no_wrap=True)
        for code in list(runs)[1:]:
            t.add_column(f"{code} (x)", justify="right", no_wrap=True)
        for k in runs["this checkout"][0]:
            cells = []
            for code, rounds in runs.items():
                have = [r for r in rounds if k in r]
                if not have:
                    cells.append("n/a")
                    continue
                wall = statistics.median(r[k][0] for r in have)
                ratio = statistics.median(r[k][0] / r[bare][0] for r in have)
                cells.append(f"{1e3 * wall:.2f} ({ratio:.2f})")
                if code == "this checkout":
                    cells.append(f"{1e3 * statistics.median(r[k][1] for r in have):.2f}")
            t.add_row(k, *cells)
        tables.append(t)
    return tables


def _print(results: dict, lidar: dict, args: argparse.Namespace) -> None:
    from rich.console import Console

    con = Console()
    load = os.getloadavg()[0]
    for t in loop_tables(results, args.scenarios, args.rounds, args.duration, load):
        con.print(t)
    for t in lidar_tables(lidar) if lidar else []:
        con.print(t)


def _loop_rounds(codes: list, args: argparse.Namespace) -> dict[str, dict[str, list[dict]]]:
    """The closed loops: each code per scenario per round, in turns."""
    results: dict[str, dict[str, list[dict]]] = {
        c: {s: [] for s in args.scenarios} for c, _, _ in codes
    }
    # not counted: a fresh checkout's first run compiles its numba kernels
    # (5-8 s, cached in its tree) and fills Mesa's shader cache
    for scenario in args.scenarios:
        for _, tree, over in codes:
            _child(tree, scenario, 0.5, over)
    for r in range(args.rounds):
        for scenario in args.scenarios:
            for label, tree, over in in_turn(codes, r):
                out = _child(tree, scenario, args.duration, over)
                results[label][scenario].append(out)
                print(f"round {r + 1}: {scenario} {label} RTF {out['rtf']:.2f}", flush=True)
    return results


def _lidar_rounds(codes: list, rounds: int) -> dict[str, dict[str, list[dict]]]:
    """The LiDAR rows: this checkout's in this process, or each code's in a process of
    its own, in turns, ``rounds`` times (a revision without these parts is left out)."""
    scenes = ("busy_street", "slalom_10")
    if len(codes) == 1:
        return {"this checkout": {s: [lidar_rows(s)] for s in scenes}}
    lidar: dict[str, dict[str, list[dict]]] = {c: {s: [] for s in scenes} for c, _, _ in codes}
    for r in range(rounds):
        for s in scenes:
            for label, tree, _ in in_turn(codes, r):
                try:
                    lidar[label][s].append(_lidar_child(tree, s))
                except RuntimeError as e:
                    print(f"round {r + 1}: LiDAR rows of {label}: {e}")
            print(f"round {r + 1}: LiDAR rows of {s}", flush=True)
    return lidar


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenarios", nargs="+", default=["slalom_10", "busy_street"])
    ap.add_argument("--duration", type=float, default=10.0, help="simulated s per run")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--compare", nargs="*", default=[], metavar="REV")
    ap.add_argument("--lidar-backend", choices=["embree", "mujoco"], default=None,
                    help="this checkout's runs: override [sensors.lidar] backend")  # fmt: skip
    ap.add_argument("--no-loop", action="store_true", help="only the LiDAR rows")
    ap.add_argument("--no-lidar", action="store_true", help="only the closed loops")
    ap.add_argument("--json", type=Path, default=None, help="write the numbers here")
    args = ap.parse_args()
    root = repo_root(HERE)
    results: dict[str, dict[str, list[dict]]] = {}
    lidar: dict[str, dict[str, list[dict]]] = {}
    try:
        with checkouts(root, args.compare) as trees:
            codes: list[tuple[str, Path, dict]] = [
                ("this checkout", root, {"lidar_backend": args.lidar_backend}),
                *((sha, tree, {}) for sha, tree in trees),
            ]
            if not args.no_loop:
                results = _loop_rounds(codes, args)
            if not args.no_lidar:
                lidar = _lidar_rounds(codes, args.rounds)
    except UnknownRevision as e:
        print(f"loop.py: unknown git revision {str(e)!r}", file=sys.stderr)
        return 2
    if args.no_loop:
        args.scenarios = []
    _print(results, lidar, args)
    if args.json:
        args.json.write_text(
            json.dumps({"loop": results, "lidar": lidar, "load": os.getloadavg()}, indent=1)
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
