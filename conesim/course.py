"""Track courses: cones from a Formula Student track file.

``course.type = "track"`` places cones read from a track CSV (the EUFS simulator's format:
``tag,x,y,direction,x_variance,y_variance,xy_covariance``; tags ``blue``, ``yellow``,
``orange``, ``big_orange`` and ``car_start``). :class:`TrackCourse` is the ``[course]``
table, :func:`read_track_csv` the file reader, :func:`track_cones` the cones a scenario
places and the track's start pose. Errors are :class:`TrackError` with one line naming the
file (and line); :mod:`conesim.scenario` prefixes the scenario file and key.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

TrackTag = Literal["blue", "yellow", "orange", "big_orange"]

#: the cone kind (``sim.world.CONE_KINDS``) placed for each tag
KIND_OF_TAG = {
    "blue": "fs_small_blue",
    "yellow": "fs_small_yellow",
    "orange": "fs_small_orange",
    "big_orange": "fs_large_orange",
}

TRACK_HEADER = ["tag", "x", "y", "direction", "x_variance", "y_variance", "xy_covariance"]


class TrackError(ValueError):
    """A track file that cannot give the course asked for; one line naming the file."""


class TrackCourse(BaseModel):
    """Cones from a Formula Student track CSV (tag,x,y,direction,x_variance,y_variance,
    xy_covariance). ``tags`` selects which cones are placed, ``stride`` keeps every
    n-th; a ``car_start`` row, if present, sets the start pose unless ``[vehicle.start]``
    is given."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    type: Literal["track"]
    file: str
    tags: list[TrackTag] = ["blue", "yellow"]
    stride: int = Field(1, ge=1, le=10)
    first: int = Field(0, ge=0)
    limit: int = Field(0, ge=0, description="0 = all")


@dataclass(frozen=True)
class TrackRow:
    tag: str
    x_m: float
    y_m: float
    direction_rad: float


def track_path(scenario_path: Path, file: str) -> Path:
    """The track file ``file`` names, relative to the scenario file's folder."""
    p = Path(file)
    return p if p.is_absolute() else (scenario_path.parent / p).resolve()


def read_track_csv(path: Path) -> list[TrackRow]:
    """Reads a Formula Student track CSV; raises ValueError with the line on a bad row."""
    rows: list[TrackRow] = []
    with path.open(newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None or [h.strip() for h in header] != TRACK_HEADER:
            raise TrackError(f"{path}: header must be {','.join(TRACK_HEADER)}")
        for lineno, row in enumerate(reader, start=2):
            if not row:
                continue
            try:
                rows.append(TrackRow(row[0].strip(), float(row[1]), float(row[2]), float(row[3])))
            except (IndexError, ValueError):
                raise TrackError(f"{path}:{lineno}: bad row {row!r}") from None
    return rows


def check_track(course: TrackCourse, scenario_path: Path) -> None:
    """Raises :class:`TrackError` unless the track file gives the course."""
    track = track_path(scenario_path, course.file)
    if not track.is_file():
        raise TrackError(f"no such track file {track}")
    read_track_csv(track)


def track_cones(
    course: TrackCourse, scenario_path: Path
) -> tuple[list[tuple[str, float, float]], tuple[float, float, float] | None]:
    """The cones ``(kind, x_m, y_m)`` in the course frame and the ``car_start`` pose."""
    rows = read_track_csv(track_path(scenario_path, course.file))
    picked = [r for r in rows if r.tag in course.tags][course.first :: course.stride]
    if course.limit:
        picked = picked[: course.limit]
    start = next(((r.x_m, r.y_m, r.direction_rad) for r in rows if r.tag == "car_start"), None)
    return [(KIND_OF_TAG[r.tag], r.x_m, r.y_m) for r in picked], start
