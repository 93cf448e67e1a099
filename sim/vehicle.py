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

    The servo and drive are plain-float state machines advanced once per physics tick.
    :meth:`plan` advances them over a whole control period at once and returns the
    controls of each tick, so the caller can hand runs of equal controls to
    ``mujoco.mj_step(m, d, nstep=...)``; :meth:`step` is one tick of the same
    arithmetic written straight into ``data.ctrl``. Both give the same numbers, bit for
    bit (the tick times are accumulated by the same ``t += dt`` MuJoCo does).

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
        #: actuator ids in the order of :meth:`plan`'s columns
        self.actuator_ids = np.array(self._act_steer + self._act_drive, dtype=np.intp)
        self._pending: deque[tuple[float, float]] = deque()
        self._steer_target_rad = 0.0
        self._speed_target_mps = 0.0
        self.steer_rad = 0.0
        self.speed_ref_mps = 0.0

    def command(self, cmd: VehicleCommand, now_s: float) -> None:
        """Queues a command; its steering takes effect after the servo delay."""
        self._pending.append((now_s + self.params.steer_delay_s, float(cmd.steer_rad)))
        self._speed_target_mps = min(max(float(cmd.speed_mps), 0.0), self.params.max_speed_mps)

    def _tick(self, now_s: float) -> tuple[float, float, float, float]:
        """Advances servo and drive by one tick at time ``now_s``; returns the controls
        (left, right steer angle in rad; left, right rear wheel speed in rad/s)."""
        p, dt = self.params, self._dt_s
        pending = self._pending
        while pending and pending[0][0] <= now_s + 1e-12:
            self._steer_target_rad = pending.popleft()[1]
        lock = p.steer_lock_rad
        target = min(max(self._steer_target_rad, -lock), lock)
        max_step = p.steer_rate_radps * dt
        self.steer_rad += min(max(target - self.steer_rad, -max_step), max_step)
        left, right = ackermann_angles(self.steer_rad, p.wheelbase_m, p.track_m)
        dv = self._speed_target_mps - self.speed_ref_mps
        self.speed_ref_mps += min(max(dv, -p.max_decel_mps2 * dt), p.max_accel_mps2 * dt)
        # Electronic differential: each rear wheel at the speed of its own turn radius,
        # v * (1 -/+ (t / 2) * tan(d) / L) for the left / right wheel.
        yaw_per_m = math.tan(self.steer_rad) / p.wheelbase_m
        omega = self.speed_ref_mps / p.wheel_radius_m
        half_track = 0.5 * p.track_m
        return (
            left,
            right,
            omega * (1.0 - half_track * yaw_per_m),
            omega * (1.0 + half_track * yaw_per_m),
        )

    def step(self) -> None:
        """Advances the servo and drive by one physics step and writes ``data.ctrl``."""
        ctrl = self._tick(float(self._data.time))
        self._data.ctrl[self.actuator_ids] = ctrl

    def plan(self, n_ticks: int) -> list[tuple[tuple[float, float, float, float], int]]:
        """Advances servo and drive over the next ``n_ticks`` physics ticks.

        The tick times are ``data.time``, ``+ dt``, ... as MuJoCo will reach them, so the
        result is what ``n_ticks`` calls of :meth:`step` would have written.

        Returns:
            Runs ``(controls, count)``: write ``controls`` to ``data.ctrl[actuator_ids]``
            and step ``count`` ticks; the counts add up to ``n_ticks``.
        """
        runs: list[tuple[tuple[float, float, float, float], int]] = []
        t = float(self._data.time)
        dt = self._dt_s
        lock = self.params.steer_lock_rad
        for k in range(n_ticks):
            ctrl = self._tick(t)
            if runs and runs[-1][0] == ctrl:
                runs[-1] = (ctrl, runs[-1][1] + 1)
            else:
                runs.append((ctrl, 1))
            t += dt
            settled = (
                self.steer_rad == min(max(self._steer_target_rad, -lock), lock)
                and self.speed_ref_mps == self._speed_target_mps
                and not self._pending
            )
            if settled:  # every further tick adds exactly 0: the same controls
                runs[-1] = (ctrl, runs[-1][1] + n_ticks - 1 - k)
                break
        return runs


def step_physics(world: World, actuation: Actuation) -> None:
    """One physics step with the actuation applied first."""
    actuation.step()
    mujoco.mj_step(world.model, world.data)
