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

import numpy as np

from conesim.msgs import VehicleCommand
from sim.world import VehicleParams, World


def ackermann_angles(steer_rad: float, wheelbase_m: float, track_m: float) -> tuple[float, float]:
    """Left and right front wheel angles (rad) for a bicycle-equivalent angle.

    ``tan d_in/out = L / (R -/+ t/2)`` with ``R = L / tan d``, i.e.
    ``tan d / (1 -/+ (t / 2L) tan d)``; a positive angle
    turns left, and the left wheel is then the inner one.
    """
    tan_d = math.tan(steer_rad)
    h = 0.5 * track_m / wheelbase_m
    return math.atan(tan_d / (1.0 - h * tan_d)), math.atan(tan_d / (1.0 + h * tan_d))


class Actuation:
    """Steering servo and drive for one vehicle in one world.

    The servo and drive are advanced a whole control period at a time: :meth:`plan`
    returns the runs of equal controls over the next ticks, so the caller can hand each
    run to ``mujoco.mj_step(m, d, nstep=...)``, or write them tick by tick when a sensor
    must sample every tick; both paths see the same numbers, bit for bit. :meth:`step`
    is a one-tick plan written straight into ``data.ctrl``.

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
        ids = self.actuator_ids
        #: ``data.ctrl[ctrl_index]`` are the actuators of :meth:`plan`'s columns: a slice
        #: when they are one block (cheaper to write per run), else the ids
        self.ctrl_index: slice | np.ndarray = ids
        if np.array_equal(ids, np.arange(ids[0], ids[0] + len(ids))):
            self.ctrl_index = slice(int(ids[0]), int(ids[0]) + len(ids))
        self._pending: deque[tuple[float, float]] = deque()
        self._steer_target_rad = 0.0
        self._speed_target_mps = 0.0
        self.steer_rad = 0.0
        self.speed_ref_mps = 0.0

    def command(self, cmd: VehicleCommand, now_s: float) -> None:
        """Queues a command; its steering takes effect after the servo delay."""
        self._pending.append((now_s + self.params.steer_delay_s, float(cmd.steer_rad)))
        self._speed_target_mps = min(max(float(cmd.speed_mps), 0.0), self.params.max_speed_mps)

    def plan(self, n_ticks: int) -> tuple[list[tuple[float, float, float, float]], list[int]]:
        """Advances servo and drive over the next ``n_ticks`` physics ticks.

        The tick times are ``data.time``, ``+ dt``, ... as MuJoCo will reach them. Per
        tick: queued steering targets whose time has come apply; the angle moves towards
        the target (clipped to the lock) by at most ``steer_rate * dt``; the speed
        reference towards the target speed by at most ``accel * dt`` (``decel * dt``
        braking). Written as a scalar loop: 25 ticks of a few float operations cost less
        than the call overhead of the numpy operations that would vectorise them.

        Returns:
            ``(controls, counts)``: runs of equal controls, each ``(left, right steer
            angle in rad, left, right rear wheel speed in rad/s)`` for ``data.ctrl
            [actuator_ids]``, held for ``counts[i]`` ticks; the counts add up to
            ``n_ticks``.
        """
        p = self.params
        dt = self._dt_s
        lock, max_step = p.steer_lock_rad, p.steer_rate_radps * dt
        up, down = p.max_accel_mps2 * dt, p.max_decel_mps2 * dt
        h = 0.5 * p.track_m / p.wheelbase_m  # as ackermann_angles' (inlined below)
        inv_r = 1.0 / p.wheel_radius_m
        pending = self._pending
        steer, speed, v_target = self.steer_rad, self.speed_ref_mps, self._speed_target_mps
        target = min(max(self._steer_target_rad, -lock), lock)
        controls: list[tuple[float, float, float, float]] = []
        counts: list[int] = []
        last_steer = last_speed = math.nan  # no run yet (NaN equals nothing)
        t = float(self._data.time)
        t_last = t + (n_ticks - 1) * dt  # the period's last tick
        due = pending[0][0] if pending else math.inf
        tan, atan = math.tan, math.atan
        for i in range(n_ticks):
            if due <= t + 1e-12:
                while pending and pending[0][0] <= t + 1e-12:
                    self._steer_target_rad = pending.popleft()[1]
                    target = min(max(self._steer_target_rad, -lock), lock)
                due = pending[0][0] if pending else math.inf
            # min(max(x, -a), a) written as comparisons (the same float, NaN included)
            d_steer = target - steer
            if d_steer > max_step:
                d_steer = max_step
            elif d_steer < -max_step:
                d_steer = -max_step
            steer += d_steer
            d_speed = v_target - speed
            if d_speed > up:
                d_speed = up
            elif d_speed < -down:
                d_speed = -down
            speed += d_speed
            t += dt
            if steer == last_steer and speed == last_speed:
                counts[-1] += 1
                # A fixed point of both updates (the next tick adds nothing) with no
                # target due by the period's last tick (a margin far above the rounding
                # of the summed ``t``; with the eRod's 50 ms delay at 20 Hz, a command's
                # target falls due at the next period's first tick): the remaining
                # ticks repeat this run, bit for bit.
                if (
                    due > t_last + 1e-9
                    and steer + min(max(target - steer, -max_step), max_step) == steer
                    and speed + min(max(v_target - speed, -down), up) == speed
                ):
                    counts[-1] += n_ticks - 1 - i
                    break
                continue
            last_steer, last_speed = steer, speed
            # ackermann_angles(steer, ...), and the electronic differential: each rear
            # wheel at the speed of its own turn radius, v * (1 -/+ (t / 2) tan d / L).
            tan_d = tan(steer)
            omega = speed * inv_r
            controls.append(
                (
                    atan(tan_d / (1.0 - h * tan_d)),
                    atan(tan_d / (1.0 + h * tan_d)),
                    omega * (1.0 - h * tan_d),
                    omega * (1.0 + h * tan_d),
                )
            )
            counts.append(1)
        self.steer_rad, self.speed_ref_mps = steer, speed
        return controls, counts

    def step(self) -> None:
        """Advances the servo and drive by one physics step and writes ``data.ctrl``."""
        controls, _ = self.plan(1)
        self._data.ctrl[self.ctrl_index] = controls[0]
