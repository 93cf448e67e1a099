"""The eRod's low-level actuation: a steering servo and a drive with ramps.

The stack commands a bicycle-equivalent steering angle and a target speed
(:class:`conesim.msgs.VehicleCommand`). This module turns that into MuJoCo controls the
way the car's own low-level controllers would:

- steering servo: a transport delay, then a rate limit, then the angle limit (lock);
  the bicycle angle is split into left/right wheel angles by Ackermann geometry
  (tan d_in = L / (R - t/2), tan d_out = L / (R + t/2), R = L / tan d);
- drive: the target speed is clipped to the top speed and approached with the
  acceleration / braking limits; the rear wheels' velocity actuators track
  ``v_ref / r`` within their torque limit, split by an electronic differential.
"""

from __future__ import annotations

import math
from collections import deque

import mujoco
import numpy as np

from conesim.msgs import VehicleCommand
from sim.world import VehicleParams, World


def ackermann_angles(steer_rad: float, wheelbase_m: float, track_m: float) -> tuple[float, float]:
    """Left and right front wheel angles (rad) for a bicycle-equivalent angle.

    A positive angle turns left; the left wheel is then the inner one.
    """
    if abs(steer_rad) < 1e-9:
        return 0.0, 0.0
    radius_m = wheelbase_m / math.tan(steer_rad)  # signed, + = centre on the left
    left = math.atan(wheelbase_m / (radius_m - track_m / 2.0))
    right = math.atan(wheelbase_m / (radius_m + track_m / 2.0))
    return left, right


class Actuation:
    """Steering servo and drive for one vehicle in one world.

    Args:
        world: the compiled world (ids resolved once here).
    """

    def __init__(self, world: World) -> None:
        m = world.model
        self._data = world.data
        self.params: VehicleParams = world.vehicle
        self._dt_s = float(m.opt.timestep)
        self._act_steer = (m.actuator("steer_fl").id, m.actuator("steer_fr").id)
        self._act_drive = (m.actuator("drive_rl").id, m.actuator("drive_rr").id)
        self._pending: deque[tuple[float, float]] = deque()
        self._steer_target_rad = 0.0
        self._speed_target_mps = 0.0
        self.steer_rad = 0.0
        self.speed_ref_mps = 0.0

    def command(self, cmd: VehicleCommand, now_s: float) -> None:
        """Queues a command; its steering takes effect after the servo delay."""
        self._pending.append((now_s + self.params.steer_delay_s, float(cmd.steer_rad)))
        self._speed_target_mps = float(np.clip(cmd.speed_mps, 0.0, self.params.max_speed_mps))

    def step(self) -> None:
        """Advances the servo and drive by one physics step and writes ``data.ctrl``."""
        p, d, dt = self.params, self._data, self._dt_s
        now = float(d.time)
        while self._pending and self._pending[0][0] <= now + 1e-12:
            self._steer_target_rad = self._pending.popleft()[1]
        target = float(np.clip(self._steer_target_rad, -p.steer_lock_rad, p.steer_lock_rad))
        max_step = p.steer_rate_radps * dt
        self.steer_rad += float(np.clip(target - self.steer_rad, -max_step, max_step))
        left, right = ackermann_angles(self.steer_rad, p.wheelbase_m, p.track_m)
        d.ctrl[self._act_steer[0]] = left
        d.ctrl[self._act_steer[1]] = right

        dv = self._speed_target_mps - self.speed_ref_mps
        self.speed_ref_mps += float(np.clip(dv, -p.max_decel_mps2 * dt, p.max_accel_mps2 * dt))
        # Electronic differential: each rear wheel at the speed of its own turn radius,
        # v * (1 -/+ (t / 2) * tan(d) / L) for the left / right wheel.
        yaw_per_m = math.tan(self.steer_rad) / p.wheelbase_m
        omega = self.speed_ref_mps / p.wheel_radius_m
        d.ctrl[self._act_drive[0]] = omega * (1.0 - 0.5 * p.track_m * yaw_per_m)
        d.ctrl[self._act_drive[1]] = omega * (1.0 + 0.5 * p.track_m * yaw_per_m)


def step_physics(world: World, actuation: Actuation) -> None:
    """One physics step with the actuation applied first."""
    actuation.step()
    mujoco.mj_step(world.model, world.data)
