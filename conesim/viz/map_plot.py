"""``map.png``: a top-down plot like the thesis' GUI figure.

Crosses are the mapped cones, green the planned path, red dashes the driven path (both
in the estimated ``map`` frame, what the car believed); the true cones are drawn as
filled circles (red edge when hit) and the true driven path as a wide grey line under the
believed one, so a drifting estimate shows as two pictures that do not agree, and a
perfect one as red dashes on the grey line. Props are markers by kind, named in the
legend beside the plot (labels at each prop would overlap on a busy street).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

#: marker, colour and size per prop kind (the legend names them)
PROP_STYLE = {
    "facade": ("s", "#b9a48c", 9),
    "parked_car": ("s", "#4a6fa5", 7),
    "street_lamp": ("o", "#777777", 6),
    "pole": ("|", "#444444", 9),
    "orange_bin": ("p", "#c2691e", 7),
    "traffic_sign": ("^", "#b71c1c", 7),
    "number_plate": ("D", "#f5f5f5", 5),
}


def plot_map(result, out_path: Path, title: str | None = None) -> Path:
    """Writes the map figure of a :class:`conesim.loop.RunResult` to ``out_path``."""
    fig = map_figure(result, title)
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_path)
    plt.close(fig)
    return out_path


def map_figure(result, title: str | None = None):
    """The map figure of a :class:`conesim.loop.RunResult` (close it when done)."""
    fig, ax = plt.subplots(figsize=(11, 5.5), dpi=110)
    _plot_props(ax, result.props)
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
        # truth under, belief on top: with a ground-truth pose both stay visible
        ax.plot(
            result.true_traj[:, 0],
            result.true_traj[:, 1],
            "-",
            color="#888888",
            lw=3.0,
            alpha=0.6,
            label="driven path (true)",
            zorder=2,
        )
        ax.plot(
            result.est_traj[:, 0],
            result.est_traj[:, 1],
            "--",
            color="red",
            lw=1.2,
            label="driven path (believed)",
            zorder=4,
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
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, framealpha=0.8)
    fig.tight_layout()
    return fig


def _plot_props(ax, props) -> None:
    """One marker per prop, one legend entry per kind."""
    by_kind: dict[str, list] = {}
    for p in props:
        by_kind.setdefault(p.kind, []).append((p.x_m, p.y_m))
    for kind, xy in by_kind.items():
        marker, colour, size = PROP_STYLE.get(kind, ("s", "#888888", 7))
        x, y = zip(*xy, strict=True)
        ax.plot(
            x,
            y,
            marker,
            ls="none",
            color=colour,
            mec="#333333",
            mew=0.5 if marker != "|" else 1.5,
            ms=size,
            alpha=0.8,
            label=kind.replace("_", " "),
            zorder=1,
        )


__all__ = ["map_figure", "plot_map"]
