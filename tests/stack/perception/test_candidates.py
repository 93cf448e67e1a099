"""LiDAR candidate extraction on hand-built clouds (lidar 1.40 m above the ground)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conesim.msgs import PointCloud
from conesim.stack.perception.candidates import (
    CandidateConfig,
    base_centre_xy,
    cone_radius_at_m,
    extract_candidates,
    grid_clusters,
)

LIDAR_Z_M = 1.40
CFG = CandidateConfig()


def _T() -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (1.10, 0.0, LIDAR_Z_M)
    return T


def cone_hits(cx: float, cy: float, heights=(0.1, 0.3), offsets=(-0.6, 0.0, 0.6)) -> np.ndarray:
    """Surface points of a thesis cone (base centre cx, cy in the lidar frame) facing the
    sensor: on the circle of radius r(h), lateral offsets d = k r from the bearing."""
    u = np.array([cx, cy]) / math.hypot(cx, cy)
    n = np.array([-u[1], u[0]])
    pts = []
    for h in heights:
        r = float(cone_radius_at_m(np.array(h), CFG))
        for k in offsets:
            d = k * r
            xy = np.array([cx, cy]) - u * math.sqrt(r * r - d * d) + n * d
            pts.append((xy[0], xy[1], h - LIDAR_Z_M))
    return np.array(pts)


def cloud(xyz: np.ndarray, intensity) -> PointCloud:
    xyz = np.asarray(xyz, dtype=np.float32).reshape(-1, 3)
    inten = np.broadcast_to(np.asarray(intensity, dtype=np.uint8), (len(xyz),)).copy()
    return PointCloud(
        xyz_m=xyz,
        intensity=inten,
        ring=np.zeros(len(xyz), np.uint8),
        t_s=np.linspace(0.0, 0.1, len(xyz)),
        stamp_s=0.1,
        T_base_from_lidar=_T(),
    )


def test_cone_radius_is_linear_in_height():
    # r(h) = 0.13 + (h / 0.5) (0.025 - 0.13): r(0) = 0.13, r(0.25) = 0.0775, r(0.5) = 0.025
    np.testing.assert_allclose(
        cone_radius_at_m(np.array([0.0, 0.25, 0.5, 0.9]), CFG), [0.13, 0.0775, 0.025, 0.025]
    )


def test_one_cone_gives_its_base_centre_on_the_ground():
    cands, members = extract_candidates(cloud(cone_hits(12.0, 1.5), 45), CFG)
    assert len(cands) == 1
    # The hits are 0.06-0.11 m in front of the axis; pushed back they meet it exactly;
    # z is the ground, -1.40 m in the lidar frame.
    np.testing.assert_allclose(cands[0].xyz_lidar_m, [12.0, 1.5, -LIDAR_Z_M], atol=1e-4)
    assert cands[0].n_points == 6 and len(members[0]) == 6
    assert cands[0].max_intensity == 45


def test_naive_mean_of_hits_would_be_biased_towards_the_sensor():
    hits = cone_hits(20.0, 0.0)
    naive = hits[:, :2].mean(axis=0)
    # centre hits lie r(h) in front (0.109 and 0.067 m), side hits 0.8 r(h): ~7 cm short
    assert 20.0 - naive[0] > 0.06
    est = base_centre_xy(hits[:, :2], hits[:, 2] + LIDAR_Z_M, CFG)
    assert abs(est[0] - 20.0) < 1e-6


def test_one_point_is_enough_far_away():
    # the thesis: "only one laser point reflected from a cone is needed for detection"
    cands, _ = extract_candidates(cloud(cone_hits(30.0, -2.0, (0.15,), (0.0,)), 220), CFG)
    assert len(cands) == 1
    np.testing.assert_allclose(cands[0].xyz_lidar_m[:2], [30.0, -2.0], atol=1e-4)


def test_intensity_threshold_is_below_the_orange_surface():
    assert CFG.intensity_min < 45  # assets/cones: orange body reflectivity 45
    dim = cloud(cone_hits(10.0, 0.0), CFG.intensity_min - 1)
    assert extract_candidates(dim, CFG)[0] == []


@pytest.mark.parametrize(
    "cx, cy, why",
    [(39.0, 0.0, "beyond 38 m"), (-8.0, 0.0, "behind"), (5.0, 6.0, "outside the camera")],
)
def test_geometric_constraints(cx, cy, why):
    c = cloud(cone_hits(cx, cy), 45)
    assert extract_candidates(c, CFG, half_fov_rad=math.radians(35.2))[0] == [], why


def test_point_above_cone_height_rejects_the_spot():
    hits = cone_hits(15.0, 0.0)
    above = np.array([[14.9, 0.05, 1.2 - LIDAR_Z_M]])  # 1.2 m high, 0.1 m away (a car's rear)
    xyz = np.vstack([hits, above])
    inten = np.r_[np.full(len(hits), 45), 5]  # even a dark point above counts
    assert extract_candidates(cloud(xyz, inten), CFG)[0] == []
    far_above = above + [0.0, 1.0, 0.0]  # 1 m to the side: the cone stays
    assert len(extract_candidates(cloud(np.vstack([hits, far_above]), inten), CFG)[0]) == 1


def test_wide_cluster_is_not_a_cone():
    y = np.linspace(-1.0, 1.0, 41)  # a 2 m wide object at 0.3 m height
    wall = np.column_stack([np.full_like(y, 10.0), y, np.full_like(y, 0.3 - LIDAR_Z_M)])
    assert extract_candidates(cloud(wall, 50), CFG)[0] == []


def test_two_cones_two_candidates_ordered_by_first_point():
    xyz = np.vstack([cone_hits(8.0, -1.0), cone_hits(16.0, 2.0)])
    cands, _ = extract_candidates(cloud(xyz, 45), CFG)
    got = sorted(tuple(np.round(c.xyz_lidar_m[:2], 3)) for c in cands)
    assert got == [(8.0, -1.0), (16.0, 2.0)]


def test_grid_clusters_connects_neighbour_cells_only():
    # cells of 0.35 m: points 0.3 m apart are neighbours, 1 m apart are not
    xy = np.array([[0.0, 0.0], [0.3, 0.0], [0.6, 0.0], [2.0, 0.0]])
    np.testing.assert_array_equal(grid_clusters(xy, 0.35), [0, 0, 0, 1])
    assert grid_clusters(np.zeros((0, 2)), 0.35).size == 0
    # diagonal neighbours connect (8-neighbourhood); first appearance numbers the labels
    xy = np.array([[5.0, 5.0], [0.1, 0.1], [0.4, 0.4], [0.75, 0.05]])
    np.testing.assert_array_equal(grid_clusters(xy, 0.35), [0, 1, 1, 1])


def test_grid_clusters_image_and_flood_fill_agree():
    # The image labelling (cv2) and the cell-by-cell flood fill (grids too large for an
    # image) must give the same labels: random clumps and lone points, and one far
    # outlier that forces the flood fill.
    from conesim.stack.perception import candidates as cand

    rng = np.random.default_rng(7)
    for trial in range(20):
        centres = rng.uniform(-30.0, 30.0, (rng.integers(1, 15), 2))
        xy = np.vstack([c + rng.normal(0.0, 0.3, (rng.integers(1, 40), 2)) for c in centres])
        xy = xy[rng.permutation(len(xy))]
        image = cand.grid_clusters(xy, 0.35)
        assert image.max() + 1 >= 1 and image[0] == 0
        far = np.vstack([xy, [[1e6, -1e6]]])  # 5.7e6 x 5.7e6 cells: the flood fill
        flood = cand.grid_clusters(far, 0.35)
        np.testing.assert_array_equal(flood[:-1], image, err_msg=f"trial {trial}")
        assert flood[-1] == image.max() + 1


def test_point_mask_is_every_threshold_at_once():
    # _point_mask computes range and bearing only for the points the cheap tests keep:
    # it must equal all seven thresholds applied to every point (random points around
    # every boundary: intensity, x = 0, range min/max, the field of view, height).
    from conesim.stack.perception import candidates as cand

    rng = np.random.default_rng(5)
    n = 20000
    xyz = rng.uniform([-5, -30, -2.5], [45, 30, 0.5], (n, 3))
    intensity = rng.integers(0, 256, n).astype(np.uint8)
    height = xyz[:, 2] + 1.4
    c, half = CFG, 0.61
    r = np.hypot(xyz[:, 0], xyz[:, 1])
    want = ((intensity >= c.intensity_min) & (xyz[:, 0] > 0) & (r >= c.range_min_m)
            & (r <= c.range_max_m) & (np.abs(np.arctan2(xyz[:, 1], xyz[:, 0])) <= half)
            & (height >= c.height_min_m) & (height <= c.height_max_m))  # fmt: skip
    got = cand._point_mask(xyz, height, intensity, half, c)
    np.testing.assert_array_equal(got, want)
    assert 100 < want.sum() < n // 2
