"""The closed loop: wires the MuJoCo world (``sim``) to the autonomy stack.

One :class:`ClosedLoop` owns a world, its sensors and the stack's components. Time is
counted in physics ticks; every component runs at a period that is a whole number of
ticks (construction fails otherwise, as dm_control's ``Task.set_timesteps``).

Per control period (default 50 Hz):
    sensors due now -> perception -> estimator -> cone map -> planner -> pure pursuit
    -> VehicleCommand -> actuation, then physics ticks until the next period.
"""

from __future__ import annotations

import math
import time
from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from conesim import metrics
from conesim.msgs import (
    ConeDetection,
    Path2D,
    PointCloud,
    Pose2D,
    PoseMeasurement,
    VehicleCommand,
    WheelOdometry,
)
from conesim.rng import component_rng
from conesim.scenario import Scenario, build_layout
from conesim.stack.control.pure_pursuit import PurePursuitController
from conesim.stack.estimation.base import Estimator
from conesim.stack.estimation.bicycle import BicycleEstimator
from conesim.stack.estimation.cone_slam import ConeSlamEstimator
from conesim.stack.estimation.gnss import GnssEstimator
from conesim.stack.estimation.ground_truth import GroundTruthEstimator
from conesim.stack.estimation.vio import VioEstimator
from conesim.stack.mapping.cone_map import ConeMap
from conesim.stack.perception.pipeline import PerceptionPipeline, lidar_to_now
from conesim.stack.planning.cosine_slalom import CosineSlalomPlanner
from sim.sensors.camera import Camera
from sim.sensors.delay import period_ticks
from sim.sensors.drift import GnssReceiver, VioDrift
from sim.sensors.encoders import WheelEncoders
from sim.sensors.ground_truth import (
    GroundTruthDetector,
    GroundTruthDetectorConfig,
    GroundTruthPoseSensor,
)
from sim.sensors.lidar import PointLabels, Vlp16
from sim.vehicle import Actuation
from sim.world import Placement, World, build_world, cone_radius_m

CONTROL_RATE_HZ = 50.0
MAP_LABEL_RADIUS_M = 1.0
PERCEPTION_POSE_HISTORY = 50  # control periods of estimates kept (1 s at 50 Hz)


@dataclass
class Timing:
    """Wall time per stage (seconds), accumulated."""

    total_s: dict[str, float] = field(default_factory=lambda: defaultdict(float))
    calls: dict[str, int] = field(default_factory=lambda: defaultdict(int))

    def add(self, stage: str, seconds: float) -> None:
        self.total_s[stage] += seconds
        self.calls[stage] += 1

    def per_call_ms(self) -> dict[str, float]:
        return {k: 1e3 * v / max(self.calls[k], 1) for k, v in sorted(self.total_s.items())}


#: what :meth:`ClosedLoop.control_step` accepts: nothing (pure pursuit), a command, or a
#: function of pure pursuit's command
Command = VehicleCommand | Callable[[VehicleCommand], VehicleCommand] | None


def make_estimator(scenario: Scenario) -> Estimator:
    """The estimator the scenario names (``estimation``), configured from its tables."""
    kind = scenario.estimation
    if kind == "ground_truth":
        return GroundTruthEstimator()
    if kind == "bicycle":
        return BicycleEstimator(scenario.bicycle)
    if kind == "vio_drift":
        return VioEstimator()
    if kind == "gnss":
        return GnssEstimator(scenario.gnss_estimator, scenario.bicycle)
    if kind == "cone_slam":
        return ConeSlamEstimator(scenario.cone_slam, scenario.bicycle)
    raise ValueError(f"unknown estimation {kind!r}")


EstimationSensor = WheelEncoders | VioDrift | GnssReceiver


def make_estimation_sensors(scenario: Scenario, world: World, seed: int) -> list[EstimationSensor]:
    """The truth-derived sensors the scenario's estimator consumes, each with its own
    random stream (``encoders``, ``vio``, ``gnss``); none for ground truth."""
    kind = scenario.estimation
    use_encoders = (
        kind == "bicycle"
        or (kind == "gnss" and scenario.gnss_estimator.mode == "fused")
        or (kind == "cone_slam" and scenario.cone_slam.odometry == "bicycle")
    )
    use_vio = kind == "vio_drift" or (
        kind == "cone_slam" and scenario.cone_slam.odometry == "vio_drift"
    )
    out: list[EstimationSensor] = []
    if use_encoders:
        out.append(WheelEncoders(world, scenario.encoders, component_rng(seed, "encoders")))
    if use_vio:
        out.append(VioDrift(world, scenario.vio, component_rng(seed, "vio")))
    if kind == "gnss":
        out.append(GnssReceiver(world, scenario.gnss, component_rng(seed, "gnss")))
    return out


class ClosedLoop:
    """One run of one scenario with one seed.

    Args:
        scenario: the validated scenario.
        scenario_path: its file (track CSVs are resolved relative to it).
        seed: overrides ``scenario.seed`` when given.
        control_rate_hz: rate of the planner / controller step.
        observers: callables run after every control period with the loop (viewers,
            recorders); they must not change the simulation.
        sensors: build the VLP-16 and the camera (``loop.lidar``, ``loop.camera``);
            ``None``: on iff the scenario's perception is ``"full"``.
    """

    def __init__(
        self,
        scenario: Scenario,
        scenario_path: Path,
        seed: int | None = None,
        control_rate_hz: float = CONTROL_RATE_HZ,
        observers: Sequence[Callable[[ClosedLoop], None]] = (),
        sensors: bool | None = None,
    ) -> None:
        self.scenario = scenario
        self.seed = scenario.seed if seed is None else int(seed)
        layout = build_layout(scenario, scenario_path, component_rng(self.seed, "course"))
        self.world: World = build_world(
            layout.cones,
            layout.props,
            scenario.lighting,
            scenario.physics,
        )
        m = self.world.model
        dt = float(m.opt.timestep)
        self.control_ticks = period_ticks(control_rate_hz, dt, "control")
        self.actuation = Actuation(self.world)
        self.detector = GroundTruthDetector(self.world, GroundTruthDetectorConfig())
        self.detector_ticks = period_ticks(self.detector.config.rate_hz, dt, "detector")
        self.pose_sensor = GroundTruthPoseSensor(self.world)
        self.estimator = make_estimator(scenario)
        self.estimation_sensors = make_estimation_sensors(scenario, self.world, self.seed)
        # Sensors whose period is a whole number of control periods sample at the
        # control step (keeps the batched physics path); others need a tick hook.
        self._estimation_sensors_on_ticks = any(
            s.period_ticks % self.control_ticks for s in self.estimation_sensors
        )
        self.cone_map = ConeMap(scenario.mapping)
        self.planner = CosineSlalomPlanner(scenario.planner)
        self.controller = PurePursuitController(scenario.controller)
        self.path = Path2D()
        self.tick = 0
        self.timing = Timing()
        self.last_command = VehicleCommand(0.0, 0.0, 0.0)
        self.done = False
        self.last_detections: list[ConeDetection] = []
        #: for each mapped cone, the true cone its first detection came from (-1: none);
        #: truth for the metrics only, never seen by the stack
        self.map_truth_index: list[int] = []
        self.observers = list(observers)
        self.tick_hooks: list[Callable[[], None]] = []
        self._init_sensors(scenario, sensors)
        self.perception: PerceptionPipeline | None = None
        if scenario.perception == "full":
            self.perception = PerceptionPipeline(scenario.detector)
        #: the last processed scan (issue 4): candidates_xyz_lidar_m, boxes_px, scores,
        #: accepted, t_s
        self.perception_debug: dict[str, Any] = {}
        self._pose_times: list[float] = []
        self._pose_hist: list[np.ndarray] = []
        if self._estimation_sensors_on_ticks:
            self.tick_hooks.extend(s.on_tick for s in self.estimation_sensors)
        self._sensed_tick = -1
        self._sensed_pose = Pose2D(0.0, 0.0, 0.0)

        self.initial_cones_xyz = self.world.cone_positions_xyz()
        n = len(self.initial_cones_xyz)
        self.max_tilt_rad = np.zeros(n)
        self.touched = np.zeros(n, dtype=bool)
        self._car_tree = int(m.body_treeid[self.world.chassis_body_id])
        self._cones_awake_before = True
        #: True when every cone was asleep at this control step and the last one: none
        #: can have moved, tilted or been touched in between (contact wakes a cone)
        self.cones_settled = False
        self._ego_geom = np.isin(m.geom_bodyid, self.world.ego_body_ids)
        self.log: dict[str, list[Any]] = defaultdict(list)
        self._wall_start = time.perf_counter()

    def _init_sensors(self, scenario: Scenario, sensors: bool | None) -> None:
        """The VLP-16 (a tick hook casts its slices) and the camera, when on."""
        on = scenario.perception == "full" if sensors is None else bool(sensors)
        self.lidar: Vlp16 | None = None
        self.camera: Camera | None = None
        self.latest_cloud: PointCloud | None = None
        self.latest_cloud_labels: PointLabels | None = None
        self.new_cloud = False
        if not on:
            return
        cfg = scenario.sensors
        self.lidar = Vlp16(self.world, cfg.lidar, component_rng(self.seed, "lidar"))
        self.camera = Camera(self.world, cfg.camera, component_rng(self.seed, "camera"))
        self.tick_hooks.append(self._lidar_tick)

    def _lidar_tick(self) -> None:
        """After each physics tick: cast the LiDAR's slice; keep a finished scan.
        ``new_cloud`` is True during the control period after the one a scan finished in."""
        if (self.tick - 1) % self.control_ticks == 0:
            self.new_cloud = False
        assert self.lidar is not None
        t0 = time.perf_counter()
        cloud = self.lidar.on_tick()
        if cloud is not None:
            self.latest_cloud = cloud
            self.latest_cloud_labels = self.lidar.last_labels
            self.new_cloud = True
        self.timing.total_s["lidar"] += time.perf_counter() - t0
        if cloud is not None:
            self.timing.calls["lidar"] += 1

    def close(self) -> None:
        """Frees the camera's renderers (the loop can still step, without images)."""
        if self.camera is not None:
            self.camera.close()

    # -- one control period ------------------------------------------------------------
    # Each stage is its own method so that sensors, perception and estimation sources
    # plug in at one place each.
    def _update_estimate(self) -> Pose2D:
        """Feeds the estimator the pose/odometry messages due now; returns its estimate."""
        t0 = time.perf_counter()
        if not self.estimation_sensors:
            self.estimator.on_pose(self.pose_sensor.measure())
        elif self.tick > 0 and not self._estimation_sensors_on_ticks:
            for sensor in self.estimation_sensors:
                sensor.on_tick()
        now = float(self.world.data.time)
        due = [m for s in self.estimation_sensors for m in s.due(now)]
        for msg in sorted(due, key=lambda m: m.t_s):  # stable: sensor order breaks ties
            if isinstance(msg, WheelOdometry):
                self.estimator.on_odometry(msg)
            elif isinstance(msg, PoseMeasurement):
                self.estimator.on_pose(msg)
            else:
                self.estimator.on_fix(msg)
        pose = self.estimator.pose()
        self.timing.add("estimation", time.perf_counter() - t0)
        return pose

    def _perceive(self, pose: Pose2D) -> list[ConeDetection] | None:
        """Cone detections in ``base`` if the perception front end produced any now.

        ``perception = "full"``: on a new scan, LiDAR candidates -> camera crops ->
        classifier (issue 4); the detections, made in ``base`` at their points' fire
        times, are moved to ``base`` now through the estimator's recent poses.
        """
        if self.perception is not None:
            return self._perceive_full(pose)
        if self.tick % self.detector_ticks != 0:
            return None
        t0 = time.perf_counter()
        detections = self.detector.detect()
        self.timing.add("perception", time.perf_counter() - t0)
        return detections

    def _perceive_full(self, pose: Pose2D) -> list[ConeDetection] | None:
        t_now = float(self.world.data.time)
        self._pose_times.append(t_now)
        self._pose_hist.append(pose.as_array())
        if len(self._pose_times) > PERCEPTION_POSE_HISTORY:
            del self._pose_times[0], self._pose_hist[0]
        if not self.new_cloud or self.latest_cloud is None or self.camera is None:
            # At the start nothing has been seen yet: an empty batch lets the planner lay
            # its initial straight path (the first scan ends 1 / rate_hz later).
            return [] if self.tick == 0 else None
        assert self.perception is not None
        t0 = time.perf_counter()
        now = Pose2D(pose.x_m, pose.y_m, pose.yaw_rad, t_now)
        times, hist = np.array(self._pose_times), np.array(self._pose_hist)
        T = np.asarray(self.latest_cloud.T_base_from_lidar)

        def to_now(xyz: np.ndarray, t_s: np.ndarray) -> np.ndarray:
            return lidar_to_now(xyz, t_s, times, hist, now, T)

        detections = self.perception.process(self.latest_cloud, self.camera, to_now, t_now)
        dbg = self.perception.last_debug
        self.perception_debug = dbg.as_dict()
        self.timing.add("perception", time.perf_counter() - t0)
        for stage, seconds in dbg.stage_s.items():
            self.timing.add(f"perception.{stage}", seconds)
        return detections

    def _map_and_plan(self, pose: Pose2D, detections: list[ConeDetection] | None) -> None:
        if detections is None:
            return
        self.last_detections = detections
        t0 = time.perf_counter()
        # Cone localisation sees the batch before the map adds it (issue 5).
        self.estimator.on_detections(detections, self.cone_map.cones_xy_map_m)
        pose = self.estimator.pose()
        self.timing.add("estimation", time.perf_counter() - t0)
        t0 = time.perf_counter()
        new = self.cone_map.add(pose, detections)
        self._label_new_map_cones(detections)
        t1 = time.perf_counter()
        self.timing.add("mapping", t1 - t0)
        if len(new) or self.tick == 0:
            self.path = self.planner.update(self.cone_map.cones_xy_map_m, pose)
            self.timing.add("planning", time.perf_counter() - t1)

    def _label_new_map_cones(self, detections: list[ConeDetection]) -> None:
        """Names the true cone behind each cone the map just added: its detection placed
        with the *true* pose, matched to the nearest true cone now within 1 m. Placed
        with the estimated pose instead, a drifting estimate would blame the wrong cone."""
        added = self.cone_map.last_added_from
        if added.size == 0:
            return
        true_pose = self.world.vehicle_pose()
        xy = true_pose.transform_to_map(np.array([detections[k].xy_base_m[:2] for k in added]))
        truth = self.world.cone_positions_xyz()[:, :2]
        self.map_truth_index.extend(
            int(i) for i in metrics.truth_index_of(xy, truth, MAP_LABEL_RADIUS_M)
        )

    def _sense_and_plan(self) -> Pose2D:
        pose = self._update_estimate()
        self._map_and_plan(pose, self._perceive(pose))
        return self.estimator.pose()  # cone localisation may have corrected it

    def sense(self) -> Pose2D:
        """Runs the sensors, perception, estimator, map and planner due at this tick.

        Runs once per tick (a second call at the same tick returns the same estimate), so
        a caller may sense before :meth:`control_step` (the env does, for the observation
        of the next period) without changing what the stack sees.

        Returns:
            The pose estimate of ``base`` in ``map``.
        """
        if self._sensed_tick != self.tick:
            self._sensed_pose = self._sense_and_plan()
            self._sensed_tick = self.tick
        return self._sensed_pose

    def control_step(self, command: Command = None) -> VehicleCommand:
        """Runs one control period: sense, plan, control (or apply ``command``), physics.

        Args:
            command: ``None``: pure pursuit drives. A :class:`VehicleCommand`: applied
                instead, and pure pursuit is not run (the course counts as complete when
                the car stops near the path end with a command speed below 0.05 m/s).
                A callable: called with pure pursuit's command, returns the command to
                apply (residual policies).

        Returns:
            The command applied.
        """
        d = self.world.data
        pose = self.sense()
        speed = self.world.vehicle_speed_mps()
        if isinstance(command, VehicleCommand):
            auto = cmd = command
        else:
            t0 = time.perf_counter()
            auto = self.controller.step(
                pose, speed, self.path, self.scenario.vehicle.target_speed_mps, float(d.time)
            )
            self.timing.add("control", time.perf_counter() - t0)
            cmd = auto if command is None else command(auto)
        self.actuation.command(cmd, float(d.time))
        self.last_command = cmd
        self._log(pose, speed, cmd)
        t1 = time.perf_counter()
        self._advance_physics()
        self._watch_cones()
        self.timing.add("physics", time.perf_counter() - t1)
        if self._course_complete(pose, speed, auto):
            self.done = True
        for observe in self.observers:
            observe(self)
        return cmd

    def _advance_physics(self) -> None:
        """Physics ticks until the next control period; ``tick_hooks`` run after each
        tick (sensors that must sample every physics step, e.g. the LiDAR's slices).

        The servo and drive are planned for the whole period (:meth:`Actuation.plan`);
        without hooks each run of equal controls is one ``mj_step(..., nstep=k)`` call:
        the same numbers as tick by tick, bit for bit.
        """
        m, d = self.world.model, self.world.data
        controls, counts = self.actuation.plan(self.control_ticks)
        ids = self.actuation.actuator_ids
        if self.tick_hooks:
            for ctrl, count in zip(controls, counts, strict=True):
                d.ctrl[ids] = ctrl
                for _ in range(count):
                    mujoco.mj_step(m, d)
                    self.tick += 1
                    for hook in self.tick_hooks:
                        hook()
            return
        for ctrl, count in zip(controls, counts, strict=True):
            d.ctrl[ids] = ctrl
            mujoco.mj_step(m, d, count)
        self.tick += self.control_ticks

    def _watch_cones(self) -> None:
        """Tilt and touch of the cones. A sleeping cone has not moved since it fell
        asleep, so with every cone asleep now and at the last look there is nothing new.
        """
        d = self.world.data
        # Trees: the car and the cones (props have no joints).
        awake = d.ntree_awake - int(d.tree_awake[self._car_tree]) > 0
        self.cones_settled = not (awake or self._cones_awake_before)
        self._cones_awake_before = awake
        if self.cones_settled:
            return
        if len(self.initial_cones_xyz):
            np.maximum(self.max_tilt_rad, self.world.cone_tilt_rad(), out=self.max_tilt_rad)
        if d.ncon:
            g = d.contact.geom[: d.ncon]
            cone = self.world.geom_cone_index[g]
            ego = self._ego_geom[g]
            hit = (ego[:, 0] & (cone[:, 1] >= 0)) | (ego[:, 1] & (cone[:, 0] >= 0))
            if hit.any():
                idx = np.where(ego[:, 0], cone[:, 1], cone[:, 0])[hit]
                self.touched[idx] = True

    def _course_complete(self, pose: Pose2D, speed: float, auto: VehicleCommand) -> bool:
        """The path has been driven to its end and the car has stopped."""
        xy = self.path.xy_map_m
        if len(self.cone_map) == 0 or len(xy) < 2:
            return False
        end_x, end_y = xy[-1].tolist()
        near_end = math.hypot(end_x - pose.x_m, end_y - pose.y_m) < 3.0
        return bool(near_end and auto.speed_mps < 0.05 and speed < 0.2)

    def _log(self, est: Pose2D, speed: float, cmd: VehicleCommand) -> None:
        true = self.world.vehicle_pose()
        self.log["t_s"].append(true.t_s)
        self.log["true_pose"].append(true.as_array())
        self.log["est_pose"].append(est.as_array())
        self.log["speed_mps"].append(speed)
        self.log["steer_rad"].append(self.actuation.steer_rad)
        self.log["cmd_steer_rad"].append(cmd.steer_rad)
        self.log["cmd_speed_mps"].append(cmd.speed_mps)

    # -- whole run ---------------------------------------------------------------------
    def run(self, duration_s: float | None = None, progress=None) -> RunResult:
        """Runs until the course is complete or the duration is reached.

        Args:
            duration_s: overrides the scenario's duration.
            progress: optional callable ``progress(sim_time_s, duration_s)``.
        """
        duration = self.scenario.duration_s if duration_s is None else duration_s
        d = self.world.data
        while d.time < duration - 1e-9 and not self.done:
            self.control_step()
            if progress is not None:
                progress(float(d.time), duration)
        self.close()
        return self.result()

    def result(self) -> RunResult:
        """Metrics of the run so far, from ground truth."""
        wall = time.perf_counter() - self._wall_start
        return RunResult.from_loop(self, wall)


@dataclass
class RunResult:
    """What a run produced: metrics for ``results.json`` and arrays for the plots."""

    metrics: dict[str, Any]
    true_traj: np.ndarray
    est_traj: np.ndarray
    t_s: np.ndarray
    speed_mps: np.ndarray
    steer_rad: np.ndarray
    true_cones_xy_m: np.ndarray
    final_cones_xy_m: np.ndarray
    hit: np.ndarray
    map_cones_xy_m: np.ndarray
    path_xy_m: np.ndarray
    props: list[Placement]
    scenario_name: str

    @classmethod
    def from_loop(cls, loop: ClosedLoop, wall_s: float) -> RunResult:
        w = loop.world
        traj = np.array(loop.log["true_pose"]).reshape(-1, 3)
        est = np.array(loop.log["est_pose"]).reshape(-1, 3)
        cones0 = loop.initial_cones_xyz
        final = w.cone_positions_xyz()
        hit = metrics.cones_hit(cones0, final, loop.max_tilt_rad, loop.touched)
        true_xy = cones0[:, :2]
        radius = cone_radius_m(w)
        clearance = metrics.footprint_clearance(traj, true_xy, radius, w.vehicle.footprint_m)
        x_mid = 0.5 * (w.vehicle.footprint_m[0] + w.vehicle.footprint_m[1])
        passed = metrics.sides_passed(traj, true_xy, x_ref_m=x_mid)
        map_xy = loop.cone_map.cones_xy_map_m
        truth_index = np.array(loop.map_truth_index, dtype=np.int64)
        planned = metrics.planned_sides(truth_index, loop.path.cone_sides, len(true_xy))
        duplicate = metrics.duplicate_map_cones(truth_index)
        first = (truth_index >= 0) & ~duplicate
        map_err = np.linalg.norm(map_xy[first] - true_xy[truth_index[first]], axis=1)
        wrong = (passed != 0) & (planned != 0) & (passed != planned)
        ok_cone = (passed != 0) & (passed == planned) & ~hit
        lat = metrics.distance_to_polyline(est[:, :2], loop.path.xy_map_m)
        sim_time = float(w.data.time)
        m = {
            "scenario": loop.scenario.name,
            "seed": loop.seed,
            "success": bool(len(true_xy) > 0 and ok_cone.all()),
            "cones_total": int(len(true_xy)),
            "cones_hit": int(hit.sum()),
            "cones_passed": int((passed != 0).sum()),
            "wrong_side": int(wrong.sum()),
            "cones_unmapped": int(len(true_xy) - len(set(truth_index[truth_index >= 0]))),
            "false_cones_in_map": int((truth_index < 0).sum()),
            "duplicate_cones_in_map": int(duplicate.sum()),
            "cones_mapped": int(len(map_xy)),
            "map_error_median_m": float(np.median(map_err)) if len(map_err) else None,
            "map_error_max_m": float(map_err.max()) if len(map_err) else None,
            "min_clearance_m": float(clearance.min()) if len(clearance) else None,
            "clearance_m": [round(float(c), 4) for c in clearance],
            "side_passed": passed.tolist(),
            "side_planned": planned.tolist(),
            "hit": hit.tolist(),
            "lateral_error_mean_m": float(np.nanmean(lat)) if len(lat) else None,
            "lateral_error_max_m": float(np.nanmax(lat)) if len(lat) else None,
            "distance_m": metrics.path_length_m(traj),
            "course_complete": bool(loop.done),
            "sim_time_s": sim_time,
            "wall_time_s": wall_s,
            "real_time_factor": sim_time / wall_s if wall_s > 0 else None,
            "timing_ms": loop.timing.per_call_ms(),
        }
        return cls(
            metrics=m,
            true_traj=traj,
            est_traj=est,
            t_s=np.array(loop.log["t_s"]),
            speed_mps=np.array(loop.log["speed_mps"]),
            steer_rad=np.array(loop.log["steer_rad"]),
            true_cones_xy_m=true_xy,
            final_cones_xy_m=final[:, :2],
            hit=hit,
            map_cones_xy_m=map_xy,
            path_xy_m=loop.path.xy_map_m.copy(),
            props=w.props,
            scenario_name=loop.scenario.name,
        )
