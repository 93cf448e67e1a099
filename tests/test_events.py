"""Formula Student events: lap counting, DOO, OC and the penalised time."""

from __future__ import annotations

import numpy as np

from conesim.events import EventJudge, side_of_polyline

# A straight track: blue boundary y = +2, yellow y = -2, x from -10 to 60; the
# start/finish line between large orange cones at x = 4 and 6 on each side: x = 5.
_BLUE = [("fs_small_blue", x, 2.0) for x in range(-10, 61, 5)]
_YELLOW = [("fs_small_yellow", x, -2.0) for x in range(-10, 61, 5)]
_BIG = [("fs_large_orange", x, y) for x in (4.0, 6.0) for y in (2.0, -2.0)]
CONES = _BLUE + _YELLOW + _BIG


def _judge(laps: int = 2) -> EventJudge:
    kinds = [k for k, _, _ in CONES]
    xy = np.array([[x, y] for _, x, y in CONES], dtype=np.float64)
    # wheelbase 2 m, track 1.2 m (wheels 0.6 m either side), reference point on the axle
    return EventJudge("trackdrive", laps, kinds, xy, 2.0, 1.2, 0.0)


def test_side_of_polyline() -> None:
    line = np.array([[0.0, 0.0], [10.0, 0.0]])
    d = side_of_polyline(np.array([[5.0, 1.0], [5.0, -2.0]]), line, closed=False)
    np.testing.assert_allclose(d, [1.0, -2.0])


def test_line_between_the_large_orange_cones() -> None:
    j = _judge()
    np.testing.assert_allclose(j.line_xy_m, [[5.0, 2.0], [5.0, -2.0]])
    np.testing.assert_allclose(j.line_normal, [4.0, 0.0])  # along +x, the start heading


def _drive_through(j: EventJudge, t0: float, y: float = 0.0) -> None:
    """Two periods: x = 4.9 at t0 - 0.1, x = 5.1 at t0 (a forward crossing at ~t0)."""
    j.judge(t0 - 0.1, 4.9, y, 0.0)
    j.judge(t0, 5.1, y, 0.0)


def test_laps_doo_oc_and_penalised_time() -> None:
    j = _judge(laps=2)
    j.judge(0.0, 0.0, 0.0, 0.0)
    _drive_through(j, 1.0)  # starts lap 1
    # Off course: at y = 1.5 the left wheels are at y = 2.1, beyond the blue line y = 2.
    j.judge(5.0, 30.0, 1.5, 0.0)
    j.judge(5.1, 31.0, 1.5, 0.0)  # still out: the same excursion
    j.judge(5.2, 32.0, 0.0, 0.0)  # back in
    j.judge(5.3, 33.0, -1.5, 0.0)  # right wheels at y = -2.1: out again
    assert j.state.oc == 2
    # a backward crossing (x 5.1 -> 4.9) counts for nothing
    j.judge(10.0, 5.1, 0.0, np.pi)
    j.judge(10.1, 4.9, 0.0, np.pi)
    _drive_through(j, 21.0)  # lap 1: 21 - 1 = 20 s
    assert not j.complete
    _drive_through(j, 40.0)  # lap 2: 40 - 21 = 19 s
    assert j.complete
    m = j.metrics(doo=1)
    assert m["laps_completed"] == 2
    np.testing.assert_allclose(m["lap_times_s"], [20.0, 19.0])
    # 20 + 19 = 39 s, + 2 s for one DOO, + 2 * 10 s for two OC = 61 s
    assert m["penalised_time_s"] == 61.0
    assert m["doo"] == 1 and m["oc"] == 2 and not m["event_success"]


def test_unfinished_event_has_no_penalised_time() -> None:
    j = _judge(laps=2)
    j.judge(0.0, 0.0, 0.0, 0.0)
    _drive_through(j, 1.0)
    _drive_through(j, 21.0)
    m = j.metrics(doo=0)
    assert m["laps_completed"] == 1 and m["penalised_time_s"] is None
    assert not m["event_success"]
