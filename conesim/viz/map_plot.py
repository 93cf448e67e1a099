"""``map.png``: a top-down plot like the thesis' GUI figure.

Crosses are the mapped cones, green the planned path, red the driven path (both in the
estimated ``map`` frame, what the car believed); the true cones are drawn as filled
circles (red edge when hit) and the true driven path as a thin black line, so a
drifting estimate shows as two pictures that do not agree.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

PROP_COLOURS = {"facade": "#b9a48c", "parked_car": "#4a6fa5"}


def plot_map(result, out_path: Path, title: str | None = None) -> Path:
    """Writes the map figure of a :class:`conesim.loop.RunResult` to ``out_path``."""
    fig, ax = plt.subplots(figsize=(11, 5.5), dpi=110)
    for p in result.props:
        ax.plot(p.x_m, p.y_m, "s", color=PROP_COLOURS.get(p.kind, "#888888"), ms=7, alpha=0.7)
        ax.annotate(
            p.kind,
            (p.x_m, p.y_m),
            fontsize=6,
            color="#555555",
            xytext=(3, 3),
            textcoords="offset points",
        )
    true_xy, hit = result.true_cones_xy_m, result.hit
    if len(true_xy):
        ax.scatter(
            true_xy[~hit, 0],
            true_xy[~hit, 1],
            s=60,
            c="orange",
            edgecolors="k",
            linewidths=0.6,
            label="true cones",
            zorder=3,
        )
        if hit.any():
            ax.scatter(
                true_xy[hit, 0],
                true_xy[hit, 1],
                s=110,
                c="orange",
                edgecolors="red",
                linewidths=2.0,
                label="hit cones",
                zorder=3,
            )
            fx = result.final_cones_xy_m[hit]
            ax.scatter(
                fx[:, 0], fx[:, 1], s=30, marker="v", c="red", zorder=3, label="hit cones, final"
            )
    if len(result.path_xy_m):
        ax.plot(
            result.path_xy_m[:, 0],
            result.path_xy_m[:, 1],
            ".",
            color="limegreen",
            ms=3,
            label="planned path (believed)",
        )
    if len(result.est_traj):
        ax.plot(
            result.est_traj[:, 0],
            result.est_traj[:, 1],
            ".",
            color="red",
            ms=2,
            label="driven path (believed)",
        )
        ax.plot(
            result.true_traj[:, 0],
            result.true_traj[:, 1],
            "-",
            color="k",
            lw=0.8,
            label="driven path (true)",
        )
    if len(result.map_cones_xy_m):
        mx = result.map_cones_xy_m
        ax.plot(mx[:, 0], mx[:, 1], "x", color="navy", ms=10, mew=2, label="mapped cones")
    m = result.metrics
    verdict = "SUCCESS" if m["success"] else "FAILED"
    ax.set_title(
        title
        or (
            f"{result.scenario_name} seed {m['seed']}: {verdict} - hit {m['cones_hit']}, "
            f"wrong side {m['wrong_side']}, passed {m['cones_passed']}/{m['cones_total']}, "
            f"min clearance {m['min_clearance_m']:.2f} m"
            if m["min_clearance_m"] is not None
            else result.scenario_name
        )
    )
    ax.set_xlabel("x [m] (map = start pose)")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=7, framealpha=0.8)
    fig.tight_layout()
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_path)
    plt.close(fig)
    return out_path


__all__ = ["plot_map"]
