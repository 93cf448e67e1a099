"""Gates between a track's boundaries and the beam search over them (the centre-line
planner's first step, :mod:`conesim.stack.planning.centerline`, which describes both).

Source: J. Kabzan et al., "AMZ Driverless: The Full Autonomous Racing System", Journal of
Field Robotics 37(7), 2020, section 5: midpoints of edges between cones of opposite
boundaries as candidate waypoints, a beam search over their sequences.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from conesim.msgs import CONE_CLASSES, Pose2D

if TYPE_CHECKING:
    from conesim.stack.planning.centerline import CenterlineConfig

BLUE, YELLOW = CONE_CLASSES.index("blue"), CONE_CLASSES.index("yellow")


@dataclass(frozen=True)
class Gates:
    """Candidate gates: cone index pairs (G, 2) (M: a virtual gate's phantom cone),
    midpoints (G, 2), unit edges (G, 2), virtual (G,) bool."""

    pairs: np.ndarray
    mid_m: np.ndarray
    edge: np.ndarray
    virtual: np.ndarray


def virtual_gates(cones_xy_m: np.ndarray, classes: np.ndarray, half_width_m: float) -> Gates:
    """Two virtual gates per blue or yellow cone: its position moved ``half_width_m``
    either way along the normal of its boundary (the line through its two nearest cones
    of its colour within 8 m), the phantom partner cone index M. The search's colour rule
    keeps the one on the track's side."""
    m = len(cones_xy_m)
    pairs, mids, edges = [], [], []
    for i in np.flatnonzero((classes == BLUE) | (classes == YELLOW)).tolist():
        same = np.flatnonzero((classes == classes[i]) & (np.arange(m) != i))
        if len(same) == 0:
            continue
        d = np.hypot(*(cones_xy_m[same] - cones_xy_m[i]).T)
        near = same[np.argsort(d, kind="stable")[:2]]
        near = near[np.hypot(*(cones_xy_m[near] - cones_xy_m[i]).T) <= 8.0]
        if len(near) == 0:
            continue
        a, b = (
            (cones_xy_m[near[0]], cones_xy_m[near[1]])
            if len(near) == 2
            else (
                cones_xy_m[i],
                cones_xy_m[near[0]],
            )
        )
        t = (b - a) / max(float(np.hypot(*(b - a))), 1e-9)
        n = np.array([-t[1], t[0]])
        for sign in (1.0, -1.0):
            pairs.append((i, m))
            mids.append(cones_xy_m[i] + sign * half_width_m * n)
            edges.append(n)
    k = len(pairs)
    return Gates(
        np.array(pairs, dtype=np.int64).reshape(k, 2),
        np.array(mids).reshape(k, 2),
        np.array(edges).reshape(k, 2),
        np.ones(k, dtype=bool),
    )


def find_gates(cones_xy_m: np.ndarray, classes: np.ndarray, config: CenterlineConfig) -> Gates:
    """The candidate gates between the cones (see the module).

    Args:
        cones_xy_m: (M, 2) cones in ``map`` (m).
        classes: (M,) class indices (:data:`~conesim.msgs.CONE_CLASSES`, -1 unknown).
        config: the planner's configuration.
    """
    m = len(cones_xy_m)
    if m < 2:
        z = np.zeros((0, 2))
        return Gates(np.zeros((0, 2), dtype=np.int64), z, z, np.zeros(0, dtype=bool))
    rel = cones_xy_m[:, None, :] - cones_xy_m[None, :, :]
    d = np.hypot(rel[..., 0], rel[..., 1])
    boundary = (classes == BLUE) | (classes == YELLOW)
    same_side = (classes[:, None] == classes[None, :]) & boundary[:, None]
    ok = (d >= config.width_min_m) & (d <= config.width_max_m) & ~same_side
    np.fill_diagonal(ok, False)
    dm = np.where(ok, d, np.inf)
    k = min(config.neighbours, m - 1)
    nearest = np.argsort(dm, axis=1, kind="stable")[:, :k]
    pick = np.zeros((m, m), dtype=bool)
    rows = np.repeat(np.arange(m), k)
    pick[rows, nearest.ravel()] = True
    pick &= ok
    pick |= pick.T
    i, j = np.nonzero(np.triu(pick, 1))
    keep = _clear_of_cones(cones_xy_m, i, j, config.gate_cone_clearance_m)
    i, j = i[keep], j[keep]
    pairs = np.column_stack([i, j]).astype(np.int64)
    a, b = cones_xy_m[i], cones_xy_m[j]
    e = b - a
    real = Gates(
        pairs, 0.5 * (a + b), e / np.hypot(e[:, 0], e[:, 1])[:, None], np.zeros(len(i), bool)
    )
    if config.virtual_half_width_m <= 0.0:
        return real
    v = virtual_gates(cones_xy_m, classes, config.virtual_half_width_m)
    return Gates(
        np.vstack([real.pairs, v.pairs]),
        np.vstack([real.mid_m, v.mid_m]),
        np.vstack([real.edge, v.edge]),
        np.concatenate([real.virtual, v.virtual]),
    )


def _clear_of_cones(cones_xy_m: np.ndarray, i: np.ndarray, j: np.ndarray, r_m: float):
    """(G,) whether no third cone lies within ``r_m`` of the segment between cones ``i``
    and ``j`` (a row of cones across the track is a wall, not a gate)."""
    if len(i) == 0 or r_m <= 0.0:
        return np.ones(len(i), dtype=bool)
    a, b = cones_xy_m[i], cones_xy_m[j]
    d = b - a
    rel = cones_xy_m[None, :, :] - a[:, None, :]
    t = np.clip(np.einsum("gmk,gk->gm", rel, d) / np.einsum("gk,gk->g", d, d)[:, None], 0, 1)
    foot = a[:, None, :] + t[..., None] * d[:, None, :]
    dist = np.hypot(*(cones_xy_m[None] - foot).transpose(2, 0, 1))
    m = np.arange(len(cones_xy_m))
    dist[(m[None, :] == i[:, None]) | (m[None, :] == j[:, None])] = np.inf
    return dist.min(axis=1) > r_m


@dataclass
class _Beam:
    seq: list[int]
    xy: np.ndarray
    heading: np.ndarray
    cost: float
    length_m: float
    #: (G,) gates whose midpoint is within ``used_radius_m`` of one on the sequence
    blocked: np.ndarray
    closed: bool = False


def _successors(
    beam: _Beam,
    gates: Gates,
    cones_xy_m: np.ndarray,
    classes: np.ndarray,
    config: CenterlineConfig,
    candidates: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The gates ``candidates`` allows one step from ``beam``: (indices, step costs,
    step lengths), cheapest first."""
    v = gates.mid_m[candidates] - beam.xy
    dist = np.hypot(v[:, 0], v[:, 1])
    u = v / np.maximum(dist, 1e-12)[:, None]
    cos_turn = np.clip(u @ beam.heading, -1.0, 1.0)
    turn = np.arccos(cos_turn)
    skew_sin = np.abs(np.einsum("ij,ij->i", u, gates.edge[candidates]))
    ok = (dist > 0.5) & (dist <= config.max_step_m)
    ok &= turn <= np.radians(config.max_turn_deg)
    ok &= skew_sin <= np.sin(np.radians(config.max_skew_deg))
    # colours: the cone on the step's left may not be yellow, the right one not blue
    pa, pb = gates.pairs[candidates, 0], gates.pairs[candidates, 1]
    ra = cones_xy_m[pa] - gates.mid_m[candidates]
    a_left = u[:, 0] * ra[:, 1] - u[:, 1] * ra[:, 0] > 0
    cls = np.append(classes, -1)  # index M: a virtual gate's phantom cone
    left = np.where(a_left, cls[pa], cls[pb])
    right = np.where(a_left, cls[pb], cls[pa])
    ok &= (left != YELLOW) & (right != BLUE)
    idx = np.flatnonzero(ok)
    cost = config.turn_weight * turn[idx] ** 2 + config.skew_weight * skew_sin[idx] ** 2
    cost = cost + config.virtual_cost * gates.virtual[candidates[idx]]
    order = np.argsort(cost, kind="stable")
    return candidates[idx[order]], cost[order], dist[idx[order]]


def search_gates(
    start_pose: Pose2D,
    gates: Gates,
    cones_xy_m: np.ndarray,
    classes: np.ndarray,
    config: CenterlineConfig,
) -> tuple[list[int], bool]:
    """The best gate sequence from the start pose (beam search, see
    :mod:`~conesim.stack.planning.centerline`).

    Returns:
        ``(sequence, closed)``: gate indices in driving order, and whether the sequence
        came back to its first gate (a closed lap).
    """
    start = _Beam(
        [],
        np.array([start_pose.x_m, start_pose.y_m]),
        np.array([np.cos(start_pose.yaw_rad), np.sin(start_pose.yaw_rad)]),
        0.0,
        0.0,
        np.zeros(len(gates.pairs), dtype=bool),
    )
    beams, done = [start], []
    r2 = config.used_radius_m**2
    while beams:
        grown: list[_Beam] = []
        for b in beams:
            free = np.flatnonzero(~b.blocked)
            if b.seq and b.length_m >= config.closure_min_length_m:
                free = np.concatenate([[b.seq[0]], free])
            nxt, cost, dist = _successors(b, gates, cones_xy_m, classes, config, free)
            if len(nxt) == 0:
                done.append(b)
                continue
            for g, c, s in zip(nxt[: config.branch], cost, dist, strict=False):
                g = int(g)
                if b.seq and g == b.seq[0]:
                    done.append(
                        _Beam(b.seq, b.xy, b.heading, b.cost + c, b.length_m + s, b.blocked, True)
                    )
                    continue
                mid = gates.mid_m[g]
                rel = gates.mid_m - mid
                blocked = b.blocked | (np.einsum("ij,ij->i", rel, rel) < r2)
                blocked[g] = True
                h = (mid - b.xy) / s
                grown.append(_Beam([*b.seq, g], mid, h, b.cost + c, b.length_m + s, blocked))
        grown.sort(key=lambda b: b.cost)
        beams = _distinct(grown)[: config.beam_width]
    best = min(done, key=lambda b: (not b.closed, config.cost_m * b.cost - b.length_m))
    return best.seq, best.closed


def _distinct(beams: list[_Beam]) -> list[_Beam]:
    """Beams that end at different gates (the cheapest of each), in cost order."""
    seen: set[int] = set()
    out = []
    for b in beams:
        if b.seq[-1] not in seen:
            seen.add(b.seq[-1])
            out.append(b)
    return out
