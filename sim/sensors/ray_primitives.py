"""MuJoCo's ray-primitive intersections (``engine_ray.c``), vectorised over rays.

Each function takes n rays and n geoms (world poses, sizes) and returns what MuJoCo's
``ray_box``, ``ray_sphere``, ``ray_capsule``, ``ray_cylinder`` and ``ray_ellipsoid`` return
for each pair: the distance (-1: miss) and the world normal. ``ray_box`` follows MuJoCo's
operations one for one so that ties between coplanar faces compare as they do there.
Tested against ``mujoco.mju_rayGeom``.
"""

from __future__ import annotations

import mujoco
import numpy as np

_G = mujoco.mjtGeom
MINVAL = 1e-15  # mjMINVAL
_MINVAL = MINVAL


def _ray_quad(a, b, c):
    """Smallest non-negative root of ``a x^2 + 2 b x + c`` (-1 if none), as ``ray_quad``;
    also both roots."""
    det = b * b - a * c
    ok = det >= _MINVAL
    sq = np.sqrt(np.where(ok, det, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        x0 = np.where(ok, (-b - sq) / a, -1.0)
        x1 = np.where(ok, (-b + sq) / a, -1.0)
    return np.where(x0 >= 0, x0, np.where(x1 >= 0, x1, -1.0)), x0, x1


def _local(pos, mat, pnt, vec):
    R = mat.reshape(-1, 3, 3)
    lp = np.einsum("nji,nj->ni", R, pnt - pos)
    lv = np.einsum("nji,nj->ni", R, vec)
    return lp, lv, R


def _sphere(pos, r2, pnt, vec):
    dif = pnt - pos
    a = np.einsum("ij,ij->i", vec, vec)
    b = np.einsum("ij,ij->i", vec, dif)
    c = np.einsum("ij,ij->i", dif, dif) - r2
    return _ray_quad(a, b, c)[0]


def ray_curved(
    gtype: np.ndarray,
    pos: np.ndarray,
    mat: np.ndarray,
    size: np.ndarray,
    pnt: np.ndarray,
    vec: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Distance (-1: miss) and world normal of n rays against n curved geoms.

    Args:
        gtype: (n,) geom types (sphere, capsule, cylinder, ellipsoid).
        pos, mat, size: (n, 3), (n, 9), (n, 3) the geoms' world poses and sizes.
        pnt, vec: (n, 3) ray origins and unit directions in the world frame.
    """
    n = len(gtype)
    x = np.full(n, -1.0)
    nrm_l = np.zeros((n, 3))
    lp, lv, R = _local(pos, mat, pnt, vec)
    r = size[:, 0]
    h = size[:, 1]
    sph = gtype == _G.mjGEOM_SPHERE
    if sph.any():
        xs = _sphere(pos[sph], r[sph] ** 2, pnt[sph], vec[sph])
        x[sph] = xs
        nrm_l[sph] = lp[sph] + xs[:, None] * lv[sph]  # local frame: rotated back below
    for kind in (_G.mjGEOM_CYLINDER, _G.mjGEOM_CAPSULE):
        k = gtype == kind
        if k.any():
            x[k], nrm_l[k] = _round(kind, lp[k], lv[k], r[k], h[k], pos[k], pnt[k], vec[k])
    ell = gtype == _G.mjGEOM_ELLIPSOID
    if ell.any():
        s = 1.0 / size[ell] ** 2
        p, v = lp[ell], lv[ell]
        xe = _ray_quad((s * v * v).sum(1), (s * v * p).sum(1), (s * p * p).sum(1) - 1.0)[0]
        x[ell] = xe
        nrm_l[ell] = s * (p + xe[:, None] * v)
    nrm_l /= np.maximum(np.linalg.norm(nrm_l, axis=1, keepdims=True), _MINVAL)
    nrm = np.einsum("nij,nj->ni", R, nrm_l)
    nrm[x < 0] = 0.0
    return x, nrm


def _round(kind, lp, lv, r, h, pos, pnt, vec):
    """``ray_cylinder`` / ``ray_capsule`` in the local frame: distance, local normal."""
    n = len(r)
    cyl = kind == _G.mjGEOM_CYLINDER
    bound = r * r + h * h if cyl else (r + h) ** 2
    inside = _sphere(pos, bound, pnt, vec) >= 0
    x = np.full(n, -1.0)
    typ = np.zeros(n)
    if cyl:
        ok = np.abs(lv[:, 2]) > _MINVAL
        for side in (-1.0, 1.0):
            with np.errstate(divide="ignore", invalid="ignore"):
                sol = (side * h - lp[:, 2]) / lv[:, 2]
            p0 = lp[:, 0] + sol * lv[:, 0]
            p1 = lp[:, 1] + sol * lv[:, 1]
            take = ok & (sol >= 0) & (p0 * p0 + p1 * p1 <= r * r) & ((x < 0) | (sol < x))
            x = np.where(take, sol, x)
            typ = np.where(take, side, typ)
    a = lv[:, 0] ** 2 + lv[:, 1] ** 2
    b = lv[:, 0] * lp[:, 0] + lv[:, 1] * lp[:, 1]
    c = lp[:, 0] ** 2 + lp[:, 1] ** 2 - r * r
    sol = _ray_quad(a, b, c)[0]
    take = (sol >= 0) & (np.abs(lp[:, 2] + sol * lv[:, 2]) <= h) & ((x < 0) | (sol < x))
    x = np.where(take, sol, x)
    typ = np.where(take, 0.0, typ)
    if not cyl:
        a3 = (lv * lv).sum(1)
        for side in (1.0, -1.0):
            ld = lp.copy()
            ld[:, 2] -= side * h
            _, x0, x1 = _ray_quad(a3, (lv * ld).sum(1), (ld * ld).sum(1) - r * r)
            for xx in (x0, x1):
                z = lp[:, 2] + xx * lv[:, 2]
                half = z >= h if side > 0 else z <= -h
                take = (xx >= 0) & half & ((x < 0) | (xx < x))
                x = np.where(take, xx, x)
                typ = np.where(take, side, typ)
    x = np.where(inside, x, -1.0)
    s = lp + x[:, None] * lv
    if cyl:
        nrm = np.where((typ == 0)[:, None], s * [1.0, 1.0, 0.0], [0.0, 0.0, 1.0] * typ[:, None])
    else:
        nrm = s - np.stack([np.zeros(n), np.zeros(n), h * typ], axis=1)
        nrm[typ == 0, 2] = 0.0
    return x, nrm


def ray_box(
    pos: np.ndarray, mat: np.ndarray, size: np.ndarray, pnt: np.ndarray, vec: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``ray_box`` of n rays against n boxes, operation for operation (so that ties
    between coplanar faces of two boxes break as in ``mj_multiRay``): distance (-1:
    miss) and world normal."""
    dif = pnt - pos
    m = mat
    lp = np.stack([m[:, k] * dif[:, 0] + m[:, 3 + k] * dif[:, 1] + m[:, 6 + k] * dif[:, 2]
                   for k in range(3)], axis=1)  # fmt: skip
    lv = np.stack([m[:, k] * vec[:, 0] + m[:, 3 + k] * vec[:, 1] + m[:, 6 + k] * vec[:, 2]
                   for k in range(3)], axis=1)  # fmt: skip
    n = len(pos)
    x = np.full(n, -1.0)
    axis = np.zeros(n, np.int64)
    face_side = np.zeros(n)
    faces = ((1, 2), (0, 2), (0, 1))
    for i in range(3):
        ok = np.abs(lv[:, i]) > _MINVAL
        a, b = faces[i]
        for side in (-1.0, 1.0):
            with np.errstate(divide="ignore", invalid="ignore"):
                sol = (side * size[:, i] - lp[:, i]) / lv[:, i]
            p0 = lp[:, a] + sol * lv[:, a]
            p1 = lp[:, b] + sol * lv[:, b]
            take = ok & (sol >= 0) & (np.abs(p0) <= size[:, a]) & (np.abs(p1) <= size[:, b])
            take &= (x < 0) | (sol < x)
            x = np.where(take, sol, x)
            axis = np.where(take, i, axis)
            face_side = np.where(take, side, face_side)
    ssz = (size * size).sum(1)
    x = np.where(_sphere(pos, ssz, pnt, vec) >= 0, x, -1.0)
    nrm = mat.reshape(-1, 3, 3)[np.arange(n), :, axis] * face_side[:, None]
    nrm[x < 0] = 0.0
    return x, nrm
