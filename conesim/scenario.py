"""Scenario files: a typed TOML schema, loading with one-line errors, and course layout.

A scenario is a TOML file (see ``scenarios/``). Loading validates every key against the
pydantic models below; an unknown key, a wrong type or an out-of-range value raises
:class:`ScenarioError` whose message names the file, the key path and what is allowed.
The CLI prints that one line and exits with code 2. The tables follow ownership: the
world (``[vehicle]``, ``[course]``, ``[[props]]``, ``[lighting]``, ``[physics]``,
``[sensors.*]``) and the car's software (``[vehicle_model]``, ``[perception]``,
``[estimation]``, ``[mapping]``, ``[planner]``, ``[controller]``: the stack's
:class:`~conesim.stack.config.StackConfig`); a key of the older layout is rejected with a
hint naming its new place.

Angles are in degrees in the file (``yaw_deg``) and radians everywhere inside.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from conesim.course import TrackCourse, TrackError, check_track, track_cones
from conesim.io.config import BagConfig
from conesim.stack.config import ControllerConfig, EstimationConfig, PlannerConfig, StackConfig
from conesim.stack.control.pure_pursuit import PurePursuitConfig
from conesim.stack.mapping.cone_map import ConeMapConfig
from conesim.stack.perception.config import PerceptionConfig
from conesim.stack.planning.cosine_slalom import CosineSlalomConfig
from conesim.stack.registry import ComponentError
from conesim.stack.vehicle_model import VehicleModel
from sim.sensors import SensorsConfig
from sim.world import CONE_KINDS, PROP_KINDS, LightingConfig, PhysicsConfig, Placement

REPO_ROOT = Path(__file__).resolve().parents[1]
SCENARIO_DIR = REPO_ROOT / "scenarios"

ConeKind = Literal[CONE_KINDS]  # type: ignore[valid-type]
PropKind = Literal[PROP_KINDS]  # type: ignore[valid-type]


class ScenarioError(Exception):
    """A user's scenario is malformed; the message is one line naming file and key."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class StartPose(_Strict):
    """The vehicle's start pose in the course frame (the course file's coordinates)."""

    x_m: float = 0.0
    y_m: float = 0.0
    yaw_deg: float = Field(0.0, ge=-360.0, le=360.0)


class VehicleConfig(_Strict):
    """The simulated car (``[vehicle]``): where it starts. Its geometry is its MJCF; what
    the stack believes about it is ``[vehicle_model]``, the speed it is asked to drive
    ``[controller] target_speed_mps``."""

    start: StartPose = StartPose()


class SlalomCourse(_Strict):
    """Cones on a line ahead of the start, with optional lateral jitter (re-drawn per seed)."""

    type: Literal["slalom"]
    count: int = Field(ge=1, le=200)
    spacing_m: float = Field(8.0, ge=3.0, le=100.0)
    lateral_jitter_m: float = Field(0.0, ge=0.0, le=3.0)
    spacing_jitter_m: float = Field(0.0, ge=0.0, le=3.0)
    first_cone_m: float = Field(15.0, ge=2.0, le=200.0)
    cone: ConeKind = "thesis_cone"


class ConeEntry(_Strict):
    x_m: float
    y_m: float
    kind: ConeKind = "thesis_cone"


class ListCourse(_Strict):
    """An explicit list of cones in the course frame."""

    type: Literal["cones"]
    cones: list[ConeEntry] = Field(min_length=1)


Course = Annotated[SlalomCourse | ListCourse | TrackCourse, Field(discriminator="type")]


class PropEntry(_Strict):
    kind: PropKind
    x_m: float
    y_m: float
    yaw_deg: float = Field(0.0, ge=-360.0, le=360.0)


class Scenario(_Strict):
    """The whole scenario file: the world (simulator side) and the car's software (stack
    side), one table per owner."""

    name: str = ""
    description: str = ""
    seed: int = Field(0, ge=0, le=2**32 - 1)
    duration_s: float = Field(30.0, gt=0.0, le=3600.0)
    # The world: sim.
    vehicle: VehicleConfig = VehicleConfig()
    course: Course
    props: list[PropEntry] = []
    lighting: LightingConfig = LightingConfig()
    physics: PhysicsConfig = PhysicsConfig()
    sensors: SensorsConfig = SensorsConfig()
    # The car's software: conesim.stack (see stack_config).
    vehicle_model: VehicleModel = VehicleModel()
    perception: PerceptionConfig = PerceptionConfig()
    estimation: EstimationConfig = EstimationConfig()
    mapping: ConeMapConfig = ConeMapConfig()
    planner: PlannerConfig = PlannerConfig()
    controller: ControllerConfig = ControllerConfig()
    bag: BagConfig = BagConfig()  # conesim run --bag (conesim.io)

    def stack_config(self) -> StackConfig:
        """The stack's tables: what :class:`~conesim.stack.autonomy.Autonomy` is built with."""
        return StackConfig(**{name: getattr(self, name) for name in StackConfig.model_fields})


_WHEELBASE = "moved: write [vehicle_model] wheelbase_m"
#: Keys of the layout before the tables followed ownership (a key path) and the hint that
#: names the new place; checked in this order, before the schema sees the file.
_OLD_KEYS: dict[tuple[str, ...], str] = {
    ("detector",): "moved: write [perception] (its keys unchanged)",
    ("encoders",): "moved: write [sensors.encoders] (its keys unchanged)",
    ("vio",): "moved: write [sensors.vio] (its keys unchanged)",
    ("gnss",): "moved: write [sensors.gnss] (its keys unchanged)",
    ("bicycle", "wheelbase_m"): _WHEELBASE,
    ("bicycle",): "moved: write [estimation.bicycle] (its keys unchanged)",
    ("gnss_estimator",): "moved: write [estimation.gnss] (its keys unchanged)",
    ("cone_slam",): "moved: write [estimation.cone_slam] (its keys unchanged)",
    ("vehicle", "target_speed_mps"): "moved: write [controller] target_speed_mps",
    ("controller", "wheelbase_m"): _WHEELBASE,
    ("estimation", "bicycle", "wheelbase_m"): _WHEELBASE,
    ("controller", "pure_pursuit", "wheelbase_m"): _WHEELBASE,
    **{
        ("planner", k): f"moved: write [planner.cosine_slalom] {k}"
        for k in CosineSlalomConfig.model_fields
        if k not in PlannerConfig.model_fields
    },
    **{
        ("controller", k): f"moved: write [controller.pure_pursuit] {k}"
        for k in PurePursuitConfig.model_fields
        if k not in ControllerConfig.model_fields
    },
}


def _has(raw: object, keys: tuple[str, ...]) -> bool:
    for k in keys:
        if not isinstance(raw, dict) or k not in raw:
            return False
        raw = raw[k]
    return True


def _old_key(raw: dict) -> tuple[str, str] | None:
    """The first key of the old layout in a raw scenario dict and the hint naming its new
    place, or ``None``."""
    for key in ("perception", "estimation"):
        if key in raw and not isinstance(raw[key], dict):
            v = raw[key]
            value = f'"{v}"' if isinstance(v, str) else repr(v)
            return key, f"is now a table: write [{key}] source = {value}"
    for keys, hint in _OLD_KEYS.items():
        if _has(raw, keys):
            return ".".join(keys), hint
    return None


def _validate(path: Path, raw: dict) -> Scenario:
    """``raw`` as a :class:`Scenario`, its user components imported and checked.

    Raises:
        ScenarioError: ``<file>: <key>: <what is wrong>``, one line.
    """
    old = _old_key(raw)
    if old is not None:
        raise ScenarioError(f"{path}: {old[0]}: {old[1]}")
    try:
        scenario = Scenario.model_validate(raw)
    except ValidationError as e:
        raise ScenarioError(_format_error(path, e)) from None
    try:
        scenario.stack_config().check_components()
    except ComponentError as e:
        raise ScenarioError(f"{path}: {e}") from None
    return scenario


def _format_error(path: Path, err: ValidationError) -> str:
    first = err.errors()[0]
    key = ".".join(str(p) for p in first["loc"] if not str(p).startswith("function-after"))
    # Discriminated unions put the tag in the location ("course.slalom.count"): drop it.
    for tag in ("slalom", "cones", "track"):
        key = key.replace(f"course.{tag}", "course")
    msg = first["msg"].removeprefix("Value error, ")
    if first["type"] == "extra_forbidden":
        msg = "unknown key"
    got = first.get("input")
    got_s = "" if isinstance(got, dict | list) or got is None else f" (got {got!r})"
    more = len(err.errors()) - 1
    tail = f" [and {more} more error{'s' if more > 1 else ''}]" if more else ""
    return f"{path}: {key or '<top level>'}: {msg}{got_s}{tail}"


#: ``with_overrides`` keyword -> (table, key)
_OVERRIDE_KEYS = {"perception": ("perception", "source"), "estimation": ("estimation", "source")}


def with_overrides(scenario: Scenario, source: str | Path, **overrides: str | None) -> Scenario:
    """``scenario`` with its components' names replaced, validated like the file itself.

    Args:
        scenario: a loaded scenario.
        source: its file (for the message).
        **overrides: ``perception=`` sets ``[perception] source``, ``estimation=`` sets
            ``[estimation] source``; ``None`` values are ignored.

    Returns:
        The scenario as if the key were written into its file: nothing else changes, not
        even which keys count as given (a track's ``car_start`` still applies unless the
        file gives ``[vehicle.start]``).

    Raises:
        ScenarioError: naming the key and what is allowed.
    """
    unknown = sorted(set(overrides) - set(_OVERRIDE_KEYS))
    if unknown:
        raise TypeError(f"unknown override {unknown[0]!r}; allowed: {', '.join(_OVERRIDE_KEYS)}")
    update = {k: v for k, v in overrides.items() if v is not None}
    if not update:
        return scenario
    # Only the keys the file gave are dumped, so what was defaulted stays defaulted.
    raw = scenario.model_dump(exclude_unset=True)
    for key, value in update.items():
        table, field = _OVERRIDE_KEYS[key]
        raw[table] = {**raw.get(table, {}), field: value}
    return _validate(Path(source), raw)


def resolve_scenario_path(name_or_path: str | Path) -> Path:
    """A path as given if it exists, else ``scenarios/<name>.toml``."""
    p = Path(name_or_path)
    if p.is_file():
        return p
    cand = SCENARIO_DIR / f"{name_or_path}.toml"
    if cand.is_file():
        return cand
    known = ", ".join(sorted(q.stem for q in SCENARIO_DIR.glob("*.toml")))
    raise ScenarioError(f"{name_or_path}: no such scenario file or name (known names: {known})")


def load_scenario(name_or_path: str | Path) -> tuple[Scenario, Path]:
    """Loads and validates a scenario.

    Returns:
        The validated scenario and the file it came from.

    Raises:
        ScenarioError: with a one-line message naming file, key path and what is allowed.
    """
    path = resolve_scenario_path(name_or_path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{path}: not valid TOML: {e}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(f"{path}: cannot read: {e}") from None
    scenario = _validate(path, raw)
    if not scenario.name:
        scenario = scenario.model_copy(update={"name": path.stem})
    if isinstance(scenario.course, TrackCourse):
        try:
            check_track(scenario.course, path, _given_start(scenario), **_swing(scenario))
        except TrackError as e:
            raise ScenarioError(f"{path}: course.file: {e}") from None
    return scenario, path


@dataclass(frozen=True)
class Layout:
    """A scenario's world in the map frame: cones, props and the course-frame start pose."""

    cones: list[Placement]
    props: list[Placement]
    start_in_course: tuple[float, float, float]


def _to_map(start: tuple[float, float, float], x: float, y: float) -> tuple[float, float]:
    sx, sy, syaw = start
    c, s = math.cos(syaw), math.sin(syaw)
    dx, dy = x - sx, y - sy
    return c * dx + s * dy, -s * dx + c * dy


def _course_cones(
    scenario: Scenario, scenario_path: Path, rng: np.random.Generator
) -> tuple[list[tuple[str, float, float]], tuple[float, float, float] | None]:
    course = scenario.course
    if isinstance(course, SlalomCourse):
        x = course.first_cone_m + course.spacing_m * np.arange(course.count)
        x = x + rng.uniform(-course.spacing_jitter_m, course.spacing_jitter_m, course.count)
        y = rng.uniform(-course.lateral_jitter_m, course.lateral_jitter_m, course.count)
        sx, sy, syaw = (
            scenario.vehicle.start.x_m,
            scenario.vehicle.start.y_m,
            math.radians(scenario.vehicle.start.yaw_deg),
        )
        c, s = math.cos(syaw), math.sin(syaw)
        # The slalom generator lays cones along the start heading.
        cones = [
            (course.cone, sx + c * xi - s * yi, sy + s * xi + c * yi)
            for xi, yi in zip(x, y, strict=True)
        ]
        return cones, None
    if isinstance(course, ListCourse):
        return [(c.kind, c.x_m, c.y_m) for c in course.cones], None
    return track_cones(course, scenario_path, _given_start(scenario))


def _given_start(scenario: Scenario) -> tuple[float, float, float] | None:
    """``[vehicle.start]`` in the course frame when the file gives it, else ``None``."""
    if "start" not in scenario.vehicle.model_fields_set:
        return None
    st = scenario.vehicle.start
    return (st.x_m, st.y_m, math.radians(st.yaw_deg))


def _swing(scenario: Scenario) -> dict[str, float]:
    """The planner's pass offset and the tightest curvature the car steers (for the
    track loader's first-cone check)."""
    p, c = scenario.planner, scenario.controller.pure_pursuit
    offset_m = p.line_slalom.offset_m if p.type == "line_slalom" else p.cosine_slalom.offset_m
    return {
        "offset_m": offset_m,
        "max_curvature_1pm": math.tan(c.max_steer_rad) / scenario.vehicle_model.wheelbase_m,
    }


def build_layout(scenario: Scenario, scenario_path: Path, rng: np.random.Generator) -> Layout:
    """Places the course's cones and the props in the map frame (= start pose).

    Args:
        scenario: the validated scenario.
        scenario_path: its file (track paths are relative to it).
        rng: the course's random stream (slalom jitter).
    """
    cones_course, track_start = _course_cones(scenario, scenario_path, rng)
    st = scenario.vehicle.start
    start = (st.x_m, st.y_m, math.radians(st.yaw_deg))
    if track_start is not None and "start" not in scenario.vehicle.model_fields_set:
        start = track_start
    cones = [Placement(k, *_to_map(start, x, y)) for k, x, y in cones_course]
    props = [
        Placement(p.kind, *_to_map(start, p.x_m, p.y_m), math.radians(p.yaw_deg) - start[2])
        for p in scenario.props
    ]
    return Layout(cones=cones, props=props, start_in_course=start)


def list_scenarios() -> list[Path]:
    """Every scenario file shipped in ``scenarios/``."""
    return sorted(SCENARIO_DIR.glob("*.toml"))
