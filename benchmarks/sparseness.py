"""The thesis' LiDAR sparseness analysis, reproduced by ray casting.

Points on one 0.5 m thesis cone versus its horizontal distance from the roof-mounted
VLP-16 (1.40 m above the ground), counted with the real ray caster (no noise, no
dropout). At each distance 12 cones stand on a circle around the sensor, each at a
different phase of the azimuth grid, so one scan gives 12 samples (min / mean / max).

Thesis (Platform): "a cone is hit by less than 5 laser points from a distance more than
5.84 m and less than three laser points from a distance more than 7.33 m" (a pyramid
model at 0.4 deg horizontal resolution).

Run: ``MUJOCO_GL=egl python benchmarks/sparseness.py`` -> a table and
``docs/sensors_sparseness.png``.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

from sim.sensors.lidar import LASER_ELEVATION_DEG, LidarConfig, Vlp16  # noqa: E402
from sim.world import Placement, build_world  # noqa: E402

LIDAR_XY_M = (1.10, 0.0)
LIDAR_HEIGHT_M = 1.40
CONE_HEIGHT_M = 0.50
N_CONES = 12
DISTANCES_M = np.round(np.r_[np.arange(2.0, 16.0, 0.25), np.arange(16.0, 30.01, 0.5)], 2)
OUT = Path(__file__).resolve().parents[1] / "docs" / "sensors_sparseness.png"


def points_on_cone(distance_m: float, rate_hz: float) -> np.ndarray:
    """(N_CONES,) points on each of 12 cones at this horizontal distance."""
    step = 360.0 * rate_hz / 18000.0
    cones = []
    for k in range(N_CONES):
        az = math.radians(30.0 * k + 15.0 + step * k / N_CONES)
        cones.append(
            Placement(
                "thesis_cone",
                LIDAR_XY_M[0] + distance_m * math.cos(az),
                LIDAR_XY_M[1] + distance_m * math.sin(az),
            )
        )
    world = build_world(cones, [])
    cfg = LidarConfig(rate_hz=rate_hz, dropout=False, range_noise_std_m=0.0, range_min_m=0.5)
    lidar = Vlp16(world, cfg, np.random.default_rng(0))
    lidar.scan_now()
    idx = lidar.last_labels.cone_index
    return np.bincount(idx[idx >= 0], minlength=N_CONES)


def blind_spot_m() -> float:
    """Horizontal distance inside which a 0.5 m cone is below the lowest (-15 deg) ring."""
    return (LIDAR_HEIGHT_M - CONE_HEIGHT_M) / math.tan(math.radians(-LASER_ELEVATION_DEG.min()))


def beyond(dist: np.ndarray, counts: np.ndarray, n: int) -> float:
    """The distance beyond which every sample has fewer than n points."""
    ok = np.flatnonzero(counts >= n)
    return float(dist[ok.max() + 1]) if len(ok) and ok.max() + 1 < len(dist) else float("nan")


def main() -> None:
    rows = {}
    for rate in (10.0, 20.0):
        rows[rate] = np.array([points_on_cone(float(d), rate) for d in DISTANCES_M])
    blind = blind_spot_m()
    table = Table(title="points on a 0.5 m cone vs distance (VLP-16 at 1.40 m)")
    table.add_column("distance (m)", justify="right")
    for rate in rows:
        step = 360.0 * rate / 18000.0
        table.add_column(f"{rate:.0f} Hz ({step:.1f} deg) min/mean/max", justify="right")
    for i, d in enumerate(DISTANCES_M):
        if d % 2.0 and d not in (3.25, 3.5, 5.75, 7.25, 7.5):
            continue
        cells = [f"{rows[r][i].min()}/{rows[r][i].mean():.1f}/{rows[r][i].max()}" for r in rows]
        table.add_row(f"{d:.2f}", *cells)
    console = Console()
    console.print(table)
    for rate, c in rows.items():
        maxc = c.max(axis=1)
        console.print(
            f"{rate:.0f} Hz: every sample < 5 points beyond {beyond(DISTANCES_M, maxc, 5):.2f} m, "
            f"< 3 points beyond {beyond(DISTANCES_M, maxc, 3):.2f} m "
            f"(thesis, 0.4 deg: 5.84 m and 7.33 m)"
        )
    console.print(
        f"near blind spot: a 0.5 m cone closer than {blind:.2f} m (horizontal, from the "
        f"LiDAR) is below the -15 deg ring: {LIDAR_XY_M[0] + blind:.2f} m ahead of the rear "
        f"axle, {LIDAR_XY_M[0] + blind - 2.58:.2f} m ahead of the front bumper"
    )
    fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=110)
    for rate, c in rows.items():
        step = 360.0 * rate / 18000.0
        line = ax.plot(DISTANCES_M, c.mean(axis=1), label=f"{rate:.0f} Hz ({step:.1f} deg) mean")
        ax.fill_between(
            DISTANCES_M, c.min(axis=1), c.max(axis=1), alpha=0.2, color=line[0].get_color()
        )
    ax.axvspan(0, blind, color="grey", alpha=0.3, label=f"blind spot < {blind:.2f} m")
    for x, n in ((5.84, 5), (7.33, 3)):
        ax.plot([x], [n], "kx")
        ax.annotate(f"thesis: <{n} beyond {x} m", (x, n), textcoords="offset points", xytext=(5, 8))
    ax.set_xlabel("horizontal distance LiDAR - cone (m)")
    ax.set_ylabel("points on the cone")
    ax.set_yscale("symlog", linthresh=10)
    ax.set_xlim(DISTANCES_M[0] - 0.5, DISTANCES_M[-1])
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    OUT.parent.mkdir(exist_ok=True)
    fig.savefig(OUT)
    console.print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
