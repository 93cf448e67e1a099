"""An Embree BVH ray caster that returns what ``mujoco.mj_multiRay`` returns.

Embree 4 (the library ``embreex`` ships, called from one compiled per-ray loop,
:mod:`sim.sensors.lidar_kernel`, scenes built by :mod:`sim.sensors.embree_rt`) finds the
first triangle a ray hits in a bounding volume hierarchy in ~0.1 us a ray, where
``mj_multiRay`` tests every geom whose angular extent the ray crosses (~0.5 us a ray on
``busy_street``). Embree works in float32; every hit is therefore recomputed in float64
with MuJoCo's own formulas (``engine_ray.c``), so the distances and normals are
``mj_multiRay``'s to rounding, not to float32's ~1e-5 m:

- *flat* geoms (boxes, planes, meshes) are triangulated exactly (a box: 12 triangles; a
  plane: its rendered rectangle, front face only, as ``ray_plane``; a mesh: MuJoCo's own
  faces); the distance is the float64 intersection with the hit triangle's plane;
- *curved* geoms (spheres, capsules, cylinders, ellipsoids) enter the BVH as their
  bounding boxes (proxies), slightly enlarged; a ray goes on through the proxies it
  enters (one Embree cast of the rays still going per proxy crossed) until the next one
  starts beyond its best flat hit, and each (ray, geom) pair met is then tested once
  against the exact quadric (``ray_sphere``, ``ray_capsule``, ``ray_cylinder``,
  ``ray_ellipsoid``, vectorised): the nearest hit wins, the first entered among equal
  distances; so the silhouettes are MuJoCo's, not a tessellation's.

The geoms a caster sees are those ``mj_multiRay`` sees with the same ``geomgroup`` and
``bodyexclude`` (and none whose geom or material alpha is 0, as ``ray_eliminate``).
Geoms of bodies welded to the world are *static*: triangulated once per world. The
others (cones) have a BVH of their own at their pose when it was built; while one of
them moves, rays are cast against them with ``mj_multiRay`` itself (``flg_static = 0``),
and their BVH is rebuilt once they have stood still for two ticks (resting cones sleep
and do not move). A scan cast slice by slice (:meth:`EmbreeCaster.record`) is cast
against the static geoms once, at its end, from each ray's own fire pose
(:meth:`EmbreeCaster.flush`). Height fields are not supported; a ray crossing more
than 32 curved geoms' proxies stops looking at the 33rd.
"""

from __future__ import annotations

import bisect
import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import mujoco
import numpy as np

from sim.sensors import lidar_kernel
from sim.sensors.embree_rt import TriangleScene
from sim.sensors.lidar_kernel import MINVAL as _MINVAL
from sim.sensors.rows import take_rows

_G = mujoco.mjtGeom
# geom types as ints: numpy compares an array with a pybind11 enum one element at a time
# through Python (~0.7 us each: 3.4 ms for a cone set's 5,056 triangles), with an int in C
_PLANE, _BOX, _MESH = int(_G.mjGEOM_PLANE), int(_G.mjGEOM_BOX), int(_G.mjGEOM_MESH)
_SPHERE, _CAPSULE, _ELLIPSOID = (
    int(_G.mjGEOM_SPHERE), int(_G.mjGEOM_CAPSULE), int(_G.mjGEOM_ELLIPSOID))  # fmt: skip
FLAT_TYPES = (_PLANE, _BOX, _MESH)
CURVED_TYPES = (_SPHERE, _CAPSULE, int(_G.mjGEOM_CYLINDER), _ELLIPSOID)
_PLANE_INF_M = 1e4  # half size of a plane MuJoCo treats as infinite (size 0)
_PROXY_PAD = 1e-3  # proxies: 0.1 % + 1 mm larger than the geom's bounding box
_STEP_M = 1e-5  # past a proxy face before casting on
_MAX_PROXY_STEPS = 32
_TOP_PAD_M = 1e-2  # a ray rising from this far above a set's top misses it
#: ticks the moving geoms must stand still before their BVH is rebuilt at the new pose
_REST_TICKS = 2
_SPLIT_MIN_RAYS = 4096  # fewer rays than twice this are cast in the calling thread
#: where a scan's recorded rays are handed to the worker (fractions of the scan): few
#: and large batches, as each hand-off wakes the worker (~20 us on the loop's thread here,
#: a futex and an inter-processor interrupt in the VM) and takes the GIL twice
_OVERLAP_AT = (0.5, 0.875)
#: the overlap is used only where a scan's casts at its end cost at least this (median of
#: the first scans, cast serially): handing rays to a thread costs the loop's thread, and
#: on this 2-vCPU machine a second busy thread slows the first. Measured in turns with
#: the overlap forced on and off, 10 s runs, after the ground was cast analytically:
#: slalom_10 (~0.3 ms) RTF 7.03 on vs 8.28 off (6 pairs), busy_street (~2.8 ms) 5.60 vs
#: 5.63 (8 pairs); after the packet casts busy_street (~2 ms, up to ~3.4 in the
#: machine's slow phases, which had crossed the 3 ms this was) 4.74 vs 5.13 (8 pairs, the
#: median ratio 0.94): never a win here, so only for casts far above busy_street's
_OVERLAP_MIN_S = 6e-3
_PROBE_SCANS = 3
_PROBE_SKIP = 1

_pool_lock = threading.Lock()
_pools: dict[int, ThreadPoolExecutor] = {}


def _forget_pools() -> None:  # a forked child has none of its parent's threads
    _pools.clear()


os.register_at_fork(after_in_child=_forget_pools)


def _cpus() -> int:
    """CPUs this process may run on now (its affinity where the OS says)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def _pool(workers: int) -> ThreadPoolExecutor:
    """A process-wide pool of ``workers`` threads for the casts (the kernel holds no
    GIL); shared by every caster, so many worlds do not mean many threads."""
    with _pool_lock:
        if workers not in _pools:
            _pools[workers] = ThreadPoolExecutor(workers, thread_name_prefix="conesim-lidar")
        return _pools[workers]


# Box corners (-1/+1 per axis) and its 12 triangles.
_CORNERS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
_BOX_TRIS = np.array(
    [
        [0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5],  # -x, +x
        [0, 4, 5], [0, 5, 1], [2, 3, 7], [2, 7, 6],  # -y, +y
        [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3],  # -z, +z
    ]
)  # fmt: skip


def visible_geoms(model: mujoco.MjModel, geomgroup: np.ndarray, bodyexclude: int) -> np.ndarray:
    """Ids of the geoms ``mj_multiRay`` can hit with this filter (``ray_eliminate``)."""
    g = np.arange(model.ngeom)
    grp = np.clip(model.geom_group, 0, 5)
    ok = (geomgroup[grp] != 0) & (model.geom_bodyid != bodyexclude)
    mat = model.geom_matid
    mat_alpha = np.append(model.mat_rgba[:, 3], 1.0)  # [-1]: no material (or none at all)
    alpha = np.where(mat >= 0, mat_alpha[mat], model.geom_rgba[:, 3])
    ok &= alpha != 0
    unsupported = ok & ~np.isin(model.geom_type, FLAT_TYPES + CURVED_TYPES)
    if unsupported.any():
        kinds = sorted({_G(int(t)).name for t in model.geom_type[unsupported]})
        raise ValueError(f"embree lidar: unsupported geom types {', '.join(kinds)}")
    return g[ok]


def _to_world(local: np.ndarray, pos: np.ndarray, mat: np.ndarray) -> np.ndarray:
    """(n, k, 3) local points of n geoms -> world, with geom poses (n, 3), (n, 9)."""
    return np.einsum("nij,nkj->nki", mat.reshape(-1, 3, 3), local) + pos[:, None, :]


def _box_tris(half: np.ndarray, pos: np.ndarray, mat: np.ndarray) -> np.ndarray:
    """(n * 12, 3, 3) world triangles of n boxes with half sizes (n, 3)."""
    corners = _to_world(_CORNERS[None] * half[:, None, :], pos, mat)  # (n, 8, 3)
    return corners[:, _BOX_TRIS].reshape(-1, 3, 3)


def triangulate(
    model: mujoco.MjModel, data: mujoco.MjData, geoms: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The flat geoms among ``geoms`` as float64 world triangles, at ``data``'s poses.

    Returns:
        tris: (T, 3, 3) triangle vertices in the world frame (m).
        tri_geom: (T,) int32 geom id of each triangle.
    """
    types = model.geom_type[geoms]
    pos, mat, size = data.geom_xpos, data.geom_xmat, model.geom_size
    parts, ids = [], []
    box = geoms[types == _BOX]
    if len(box):
        parts.append(_box_tris(size[box], pos[box], mat[box]))
        ids.append(np.repeat(box, 12))
    plane = geoms[types == _PLANE]
    if len(plane):
        half = np.where(size[plane, :2] > 0, size[plane, :2], _PLANE_INF_M)
        quad = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float)[None] * half[:, None, :]
        quad = np.concatenate([quad, np.zeros((len(plane), 4, 1))], axis=2)
        w = _to_world(quad, pos[plane], mat[plane])
        parts.append(w[:, [[0, 1, 2], [0, 2, 3]]].reshape(-1, 3, 3))
        ids.append(np.repeat(plane, 2))
    for g in geoms[types == _MESH]:
        mid = model.geom_dataid[g]
        v0, nv = model.mesh_vertadr[mid], model.mesh_vertnum[mid]
        f0, nf = model.mesh_faceadr[mid], model.mesh_facenum[mid]
        vert = model.mesh_vert[v0 : v0 + nv].astype(np.float64)
        face = model.mesh_face[f0 : f0 + nf]
        w = _to_world(vert[None], pos[g][None], mat[g][None])[0]
        parts.append(w[face])
        ids.append(np.full(nf, g))
    if not parts:
        return np.zeros((0, 3, 3)), np.zeros(0, np.int32)
    return np.concatenate(parts), np.concatenate(ids).astype(np.int32)


def proxy_half_sizes(model: mujoco.MjModel, geoms: np.ndarray) -> np.ndarray:
    """(n, 3) half sizes of the local bounding boxes of curved geoms, padded."""
    s = model.geom_size[geoms]
    t = model.geom_type[geoms]
    r = s[:, 0]
    half = np.where(
        (t == _SPHERE)[:, None],
        r[:, None].repeat(3, 1),
        np.stack([r, r, s[:, 1] + np.where(t == _CAPSULE, r, 0.0)], axis=1),
    )
    half = np.where((t == _ELLIPSOID)[:, None], s, half)
    return half * (1.0 + _PROXY_PAD) + _PROXY_PAD


def _tri_planes(tris: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (T, 3) and plane offsets ``n . v`` (T,) of triangles (T, 3, 3), row
    by row (a row's numbers do not depend on the others)."""
    nrm = np.cross(tris[:, 0] - tris[:, 2], tris[:, 1] - tris[:, 2])
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), _MINVAL)
    return nrm, np.einsum("ij,ij->i", nrm, tris[:, 2])


def _plane_params(model, data, g: int, tris: np.ndarray) -> tuple | None:
    """The numbers :func:`~sim.sensors.lidar_kernel.cast_plane` needs for plane ``g``
    (its two world triangles ``tris``), where both triangles have the same normal and
    offset to the bit, as computed for the BVH (so either gives the same float64 hit);
    None otherwise (a tilted plane may differ in the last bit: it stays in the BVH)."""
    tri_n, tri_c = _tri_planes(tris)
    if not (np.array_equal(tri_n[0], tri_n[1]) and tri_c[0] == tri_c[1]):
        return None
    mat = data.geom_xmat[g].reshape(3, 3)
    size = model.geom_size[g]
    half = np.where(size[:2] > 0, size[:2], _PLANE_INF_M)
    return (
        tri_n[0].copy(), float(tri_c[0]), g, data.geom_xpos[g].copy(),
        np.ascontiguousarray(mat[:, 0]), np.ascontiguousarray(mat[:, 1]),
        float(half[0]), float(half[1]),
    )  # fmt: skip


def _scene(tris: np.ndarray) -> TriangleScene | None:
    return TriangleScene(tris) if len(tris) else None


def coplanar_partners(
    model: mujoco.MjModel, data: mujoco.MjData, boxes: np.ndarray
) -> dict[tuple[int, int], list[int]]:
    """Box faces that lie in the plane of a face of another box near them: a ray can
    hit both at the same distance, and ``mj_multiRay`` then reports the lower geom id.

    Returns:
        ``(geom, face)`` -> the other boxes, with ``face`` = 2 * axis + (side > 0) in the
        order of :data:`_BOX_TRIS` (two triangles a face).
    """
    out: dict[tuple[int, int], list[int]] = {}
    if len(boxes) < 2:
        return out
    pos, mat = data.geom_xpos[boxes], data.geom_xmat[boxes].reshape(-1, 3, 3)
    size = model.geom_size[boxes]
    rb = np.linalg.norm(size, axis=1)
    near = np.linalg.norm(pos[:, None] - pos[None], axis=2) <= rb[:, None] + rb[None] + 1e-6
    sides = np.array([-1.0, 1.0])
    axes = mat.transpose(0, 2, 1)  # rows: each box's local axes (face normals) in the world
    # The candidates, all at once: (pair, a, b) with parallel axes and two face planes
    # within 1e-6 of each other (busy_street's facades: ~2,000 near pairs, 50 ms when
    # tried one by one). Only they take the exact tests below, which keep 1e-9: any
    # rounding between the two is ~1e-14, so the same faces pass.
    pi, pj = np.nonzero(np.triu(near, 1))
    cos = np.einsum("pak,pbk->pab", axes[pi], axes[pj])
    par = np.abs(np.abs(cos) - 1.0) <= 1e-6
    k, a_, b_ = np.nonzero(par)
    i_, j_ = pi[k], pj[k]
    off_i = np.einsum("kx,kx->k", axes[i_, a_], pos[i_])[:, None] + sides * size[i_, a_][:, None]
    off_j = (np.einsum("kx,kx->k", axes[j_, b_], pos[j_])[:, None]
             + sides * size[j_, b_][:, None]) * np.sign(cos[k, a_, b_])[:, None]  # fmt: skip
    close = (np.abs(off_i[:, :, None] - off_j[:, None, :]) < 1e-6).any(axis=(1, 2))
    for i, j, a, b in zip(i_[close], j_[close], a_[close], b_[close], strict=True):
        coplanar_faces(out, boxes, axes, pos, size, int(i), int(j), int(a), int(b))
    return {k: sorted(set(v)) for k, v in out.items()}


def coplanar_faces(out: dict, boxes, axes, pos, size, i: int, j: int, a: int, b: int) -> None:
    """:func:`coplanar_partners`' exact test of boxes ``i`` and ``j`` (indices into
    ``boxes``; ``axes`` (n, 3, 3) their local axes as rows, ``pos``, ``size``): where axis
    ``a`` of one and ``b`` of the other are parallel within 1e-9 and a face plane of each
    coincides within 1e-9, each box is added to the other's face in ``out``."""
    sides = np.array([-1.0, 1.0])
    ni, nj = axes[i], axes[j]
    c = ni[a] @ nj[b]
    if abs(abs(c) - 1.0) > 1e-9:
        return
    oi = ni[a] @ pos[i] + sides * size[i, a]
    oj = (nj[b] @ pos[j] + sides * size[j, b]) * np.sign(c)
    for si, sj in zip(*np.nonzero(np.abs(oi[:, None] - oj[None]) < 1e-9), strict=True):
        out.setdefault((int(boxes[i]), 2 * a + int(si)), []).append(int(boxes[j]))
        out.setdefault((int(boxes[j]), 2 * b + int(sj)), []).append(int(boxes[i]))


# -- scenes ---------------------------------------------------------------------------
@dataclass
class _GeomSet:
    """Some geoms at one pose: flat triangles and curved proxies, each in a BVH."""

    tris: np.ndarray  # (T, 3, 3) float64 world
    tri_geom: np.ndarray  # (T,) geom id
    tri_two_sided: np.ndarray  # (T,) bool: not a plane's (a plane's: front face only)
    tri_n: np.ndarray  # (T, 3) unit normal
    tri_c: np.ndarray  # (T,) plane offset n . v
    tri_tie: np.ndarray  # (T,) bool: a box face another box shares (ties by geom id)
    flat: TriangleScene | None
    curved: np.ndarray  # (C,) curved geom ids
    curved_pose: tuple[np.ndarray, np.ndarray]  # (C, 3), (C, 9) at build time
    proxy: TriangleScene | None
    xpos: np.ndarray  # (ngeom, 3) geom poses at build time
    xmat: np.ndarray  # (ngeom, 9)
    partners: np.ndarray  # (T, K) boxes sharing a triangle's face plane, -1 padded
    top_z: float  # above every triangle and proxy (m)
    geom_size: np.ndarray  # (ngeom, 3) the model's
    proxy_tris: np.ndarray  # (12 C, 3, 3) the proxies' triangles, as in ``proxy``
    curved_type: np.ndarray  # (C,) their geom types
    #: bounding spheres of the geoms, centres (G, 3) and radii (G,), padded; None where
    #: one has none (a plane)
    spheres: tuple[np.ndarray, np.ndarray] | None = None
    #: the set's one plane, cast analytically before the rest (not in ``flat``): (normal,
    #: offset, geom, centre, axis u, axis v, half u, half v) for
    #: :func:`~sim.sensors.lidar_kernel.cast_plane`; None: any planes are in ``flat``
    plane: tuple | None = None
    plane_scene: TriangleScene | None = None  # its two triangles, for the edges
    plane_tris: np.ndarray = field(default_factory=lambda: np.zeros((0, 3, 3)))

    @classmethod
    def build(cls, model: mujoco.MjModel, data: mujoco.MjData, geoms: np.ndarray) -> _GeomSet:
        """The set of ``geoms`` at ``data``'s poses. Where exactly one of them is a plane
        whose two triangles share normal and offset to the bit (the ground), the plane is
        cast analytically, first, and the BVH holds the rest: a plane the size of the
        world in a BVH is met by every ray's traversal (busy_street's static cast 3.45 ->
        2.84 ms a scan, slalom_10's, the ground alone, 1.02 -> 0.20)."""
        planes = geoms[model.geom_type[geoms] == _PLANE]
        if len(planes) == 1:
            ptris, _ = triangulate(model, data, planes)
            plane = _plane_params(model, data, int(planes[0]), ptris)
            if plane is not None:
                rest = cls._build(model, data, geoms[geoms != planes[0]])
                rest.plane, rest.plane_scene, rest.plane_tris = plane, TriangleScene(ptris), ptris
                rest.top_z = max(rest.top_z, float(ptris[..., 2].max()) + _TOP_PAD_M)
                rest.spheres = None  # a plane has no bounding sphere
                return rest
        return cls._build(model, data, geoms)

    @classmethod
    def _build(cls, model: mujoco.MjModel, data: mujoco.MjData, geoms: np.ndarray) -> _GeomSet:
        tris, tri_geom = triangulate(model, data, geoms)
        curved = geoms[np.isin(model.geom_type[geoms], CURVED_TYPES)]
        pos, mat = data.geom_xpos[curved].copy(), data.geom_xmat[curved].copy()
        proxies = _box_tris(proxy_half_sizes(model, curved), pos, mat)
        boxes = geoms[model.geom_type[geoms] == _BOX]
        pairs = coplanar_partners(model, data, boxes)
        k = max((len(v) for v in pairs.values()), default=0)
        partners = np.full((len(tris), k), -1, np.int64)  # per triangle
        if pairs:
            first = {}  # box -> index of its first triangle
            for t in np.flatnonzero(np.r_[True, tri_geom[1:] != tri_geom[:-1]]):
                first.setdefault(int(tri_geom[t]), int(t))
            for (g, face), v in pairs.items():
                t = first[g] + 2 * face
                partners[t : t + 2, : len(v)] = v
        nrm, tri_c = _tri_planes(tris)
        return cls(
            tris=tris,
            tri_geom=tri_geom,
            tri_two_sided=model.geom_type[tri_geom] != _PLANE,
            tri_n=nrm,
            tri_c=tri_c,
            tri_tie=(partners >= 0).any(axis=1),
            flat=_scene(tris),
            curved=curved,
            curved_pose=(pos, mat),
            proxy=_scene(proxies),
            xpos=data.geom_xpos.copy(),
            xmat=data.geom_xmat.copy(),
            partners=partners,
            top_z=float(
                max(tris[..., 2].max(initial=-np.inf), proxies[..., 2].max(initial=-np.inf))
            )
            + _TOP_PAD_M,
            geom_size=np.ascontiguousarray(model.geom_size),
            proxy_tris=proxies,
            curved_type=np.ascontiguousarray(model.geom_type[curved], np.int64),
            spheres=(
                (data.geom_xpos[geoms].copy(), model.geom_rbound[geoms] * 1.001 + 1e-3)
                if len(geoms) and (model.geom_rbound[geoms] > 0).all()
                else None
            ),
        )

    def cast(
        self,
        o: np.ndarray,
        d: np.ndarray,
        dist: np.ndarray,
        geom: np.ndarray,
        cos: np.ndarray,
        normal: np.ndarray,
        a: int = 0,
        b: int | None = None,
        skip_above: bool = False,
        threads: int = 1,
        stride: int = 1,
    ) -> None:
        """Updates the nearest hits of rays ``a:b`` (``dist`` -1 for none yet, ``geom``,
        ``cos`` = ``|normal . d|``, ``normal`` (n, 3)) from origins ``o`` (n, 3) along unit
        ``d`` (n, 3) with this set's geoms (:func:`sim.sensors.lidar_kernel.cast_rays`);
        ``skip_above``: rays rising from above the set's top are not cast (they miss it);
        ``threads``: split the rays into this many contiguous parts cast at once (each ray
        on its own: the same numbers however they are split); ``stride``: the rays cast
        together in a packet are ``i, i + stride, ...`` (neighbours in space are cast
        faster; the same numbers for any stride)."""
        b = len(o) if b is None else b
        if b <= a:
            return
        if self.plane is not None:  # the plane first: the BVH's rays stop at its hits
            assert self.plane_scene is not None
            top = self.top_z if skip_above else np.inf
            pargs = (o, d, dist, geom, cos, normal, top, self.plane_scene.handle, *self.plane)
            self._run(lidar_kernel.cast_plane, a, b, threads, pargs)
        if self.flat is None and self.proxy is None:
            return
        args = (
            o, d, dist, geom, cos, normal, self.top_z if skip_above else np.inf,
            0 if self.flat is None else self.flat.handle,
            self.tri_n, self.tri_c, self.tri_geom, self.tri_two_sided, self.tri_tie,
            self.partners, self.xpos, self.xmat, self.geom_size,
            0 if self.proxy is None else self.proxy.handle,
            self.curved, self.curved_type, self.curved_pose[0], self.curved_pose[1], int(stride),
        )  # fmt: skip
        self._run(lidar_kernel.cast_rays, a, b, threads, args)

    @staticmethod
    def _run(kernel, a: int, b: int, threads: int, args: tuple) -> None:
        """``kernel`` on rays ``a:b``, split across ``threads`` where they are many."""
        if threads < 2 or b - a < 2 * _SPLIT_MIN_RAYS:
            kernel(a, b, 0, 1, *args)
            return
        pool = _pool(threads - 1)
        futures = [pool.submit(kernel, a, b, k, threads, *args) for k in range(1, threads)]
        kernel(a, b, 0, threads, *args)  # this thread's part
        for f in futures:
            f.result()


class EmbreeCaster:
    """Casts rays like ``mj_multiRay(m, d, ..., geomgroup, 1, bodyexclude, ...)``.

    Args:
        model, data: the world; static geoms are taken at ``data``'s poses now.
        geomgroup: (6,) the group filter.
        bodyexclude: a body whose geoms are never hit (the ego chassis).
        threads: threads a scan's static cast is split across (the same scans).

    :meth:`cast` casts at once. A scan cast slice by slice uses :meth:`record` per slice
    and :meth:`flush` at its end: the static geoms do not change, so every recorded ray
    is cast against them in one batch at the end; the moving geoms are cast per run of
    slices during which none of them moved, at their pose then.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        geomgroup: np.ndarray,
        bodyexclude: int,
        threads: int = 1,
    ) -> None:
        self._model, self._data = model, data
        self.threads = int(threads)
        # The static geoms of a scan cast slice by slice: into buffers of their own, by a
        # worker thread while the scan goes on (threads >= 2), merged at its end.
        self._side: tuple[np.ndarray, ...] | None = None
        self._static_from = 0  # rays before this have been handed to the static cast
        self._futures: list = []
        #: batches of rays whose static cast a worker thread did during their scan
        self.static_handoffs = 0
        #: of those, batches whose waiting rays it cast against the moving geoms too
        self.moving_handoffs = 0
        self._probe_s: list[float] = []  # the first scans' serial static casts (s)
        #: whether scans hand their static cast to a worker (decided after the first scans)
        # (never with one thread, or when this process may run on one CPU only: the
        # worker would take turns with the loop)
        self.overlap: bool | None = None if self.threads >= 2 and _cpus() >= 2 else False
        geoms = visible_geoms(model, geomgroup, bodyexclude)
        static = model.body_weldid[model.geom_bodyid[geoms]] == 0
        self.static_geoms, self.moving_geoms = geoms[static], geoms[~static]
        self._static = _GeomSet.build(model, data, self.static_geoms)
        self._static_pose = self._static_pose_now()
        self._warm_up()
        #: how many times the static geoms' BVH has been rebuilt (their model poses edited)
        self.static_rebuilds = 0
        self._moving: _GeomSet | None = None
        self._moving_bodies = np.unique(model.geom_bodyid[self.moving_geoms])
        self._moving_pose = np.zeros((0, 7))
        #: how many times the moving geoms' scene has been built
        self.rebuilds = 0
        self._pending = (0, 0)  # rays a:b recorded since the moving set was last cast
        self._geomgroup = np.asarray(geomgroup, np.uint8)
        self._bodyexclude = int(bodyexclude)
        self._last_pose = np.zeros((0, 7))
        self._still = 0
        trees = np.unique(model.body_treeid[self._moving_bodies])
        awake = data.tree_awake  # a view of the state, read every tick
        self._moving_trees, self._awake = trees, awake
        #: a view of the moving trees' flags where they are one run of ids (the cones),
        #: else None (fancy-indexed each tick)
        self._moving_awake = None
        if not len(trees) or trees[-1] - trees[0] + 1 == len(trees):
            self._moving_awake = (
                awake[int(trees[0]) : int(trees[-1]) + 1] if len(trees) else awake[:0]
            )
        self._asleep = False
        self._at_bvh_pose = False
        #: slices cast against the moving geoms by mj_multiRay (while one moved)
        self.multiray_slices = 0
        #: the wedges :meth:`record` names by row: ``(R_T (W, 3, 3), origin (W, 3), mid_rad
        #: (W,), half_rad (W,))``, the caller's arrays (read when the moving geoms are
        #: cast; the caller keeps a row as it was recorded until its scan ends)
        self.wedge_rows: tuple[np.ndarray, ...] | None = None
        #: in the recorded scans, rays ``i`` and ``i + ray_stride`` are neighbours (the
        #: same laser at the next azimuth): rays this far apart are cast together, eight
        #: to a packet (faster than eight of one firing; the same numbers for any stride)
        self.ray_stride = 1
        #: the recorded batches of this scan: first rays, last rays + 1, wedge rows or -1
        self._w_a: list[int] = []
        self._w_b: list[int] = []
        self._w_k: list[int] = []
        self._w_hits = np.zeros(64, bool)
        #: batches not cast against the moving geoms: no ray of theirs could meet them
        self.moving_culled = 0

    def _warm_up(self) -> None:
        """Loads the compiled kernels for the scans' argument types now, on one ray,
        not during the first scans (numba loads each from its cache on first use, ~10-50
        ms): the probe times those scans."""
        o, d = np.zeros((1, 3)), np.array([[0.0, 0.0, -1.0]])
        dist, gid, cos, nrm = (
            np.full(1, -1.0),
            np.full(1, -1, np.int32),
            np.zeros(1),
            np.zeros((1, 3)),
        )
        self._static.cast(o, d, dist, gid, cos, nrm)
        lidar_kernel.merge(dist, gid, cos, nrm, dist.copy(), gid.copy(), cos.copy(), nrm.copy(),
                           0, 1)  # fmt: skip
        lidar_kernel.cut(dist, gid, nrm, 0, 1, 1.0)
        rows = (np.eye(3)[None], np.zeros((1, 3)), np.zeros(1), np.full(1, 0.1))
        lidar_kernel.wedge_hits(*rows, np.zeros(1, np.int64), np.zeros((1, 3)), np.ones(1),
                                np.zeros(1, bool))  # fmt: skip

    def _static_pose_now(self) -> np.ndarray:
        g, d = self.static_geoms, self._data
        return np.concatenate([take_rows(d.geom_xpos, g), take_rows(d.geom_xmat, g)], axis=1)

    def _check_static(self) -> None:
        """Static geoms do not move in a simulation, but a tool may move them by editing
        the model (the dataset's pool world moves its props per scene): rebuild then."""
        pose = self._static_pose_now()
        if not np.array_equal(pose, self._static_pose):
            self._static = _GeomSet.build(self._model, self._data, self.static_geoms)
            self._static_pose = pose
            self.static_rebuilds += 1

    def _moving_pose_now(self) -> np.ndarray:
        """The moving geoms' bodies' poses (their geoms' poses follow from them)."""
        b, d = self._moving_bodies, self._data
        return np.concatenate([take_rows(d.xpos, b), take_rows(d.xquat, b)], axis=1)

    def _moving_set(self) -> _GeomSet | None:
        """The moving geoms' scene at their pose now (rebuilt if one has moved)."""
        if not len(self.moving_geoms):
            return None
        pose = self._moving_pose_now()
        if self._moving is None or not np.array_equal(pose, self._moving_pose):
            self._moving = _GeomSet.build(self._model, self._data, self.moving_geoms)
            self._moving_pose = pose
            self.rebuilds += 1
        return self._moving

    def cast(
        self,
        pnt: np.ndarray,
        vec: np.ndarray,
        geomid: np.ndarray,
        dist: np.ndarray,
        normal: np.ndarray,
        cutoff: float,
    ) -> None:
        """Fills ``geomid`` (n,), ``dist`` (n,) and ``normal`` (n, 3) as ``mj_multiRay``
        does (-1 and 0 for no hit within ``cutoff``) for rays from ``pnt`` (3,) or
        (n, 3) along the unit directions ``vec`` (n, 3), all in the world frame."""
        n = len(vec)
        o = np.ascontiguousarray(np.broadcast_to(np.asarray(pnt, np.float64), (n, 3)))
        vec = np.ascontiguousarray(vec, np.float64)
        dist[:] = -1.0
        geomid[:] = -1
        normal[:] = 0.0
        cos = np.zeros(n)
        moving = self._moving_set()
        if moving is not None:
            moving.cast(o, vec, dist, geomid, cos, normal)
        self._check_static()
        self._static.cast(o, vec, dist, geomid, cos, normal)
        lidar_kernel.cut(dist, geomid, normal, 0, n, float(cutoff))

    # -- deferred, slice by slice ----------------------------------------------------
    def record(
        self, a: int, b: int, bufs: tuple[np.ndarray, ...], fill_dirs, wedge: int = -1
    ) -> None:
        """Notes that rays ``a:b`` of the scan buffers ``bufs`` = (origins (n, 3),
        directions (n, 3), geomid, dist, normal (n, 3), cos (n,)) were fired now (``cos``:
        the hits' ``|normal . direction|``); ``fill_dirs(b)`` is called before the
        origins and directions of rays before ``b`` are read (the caller fills them
        lazily, each row once a scan). ``wedge``: a row of :attr:`wedge_rows`,
        ``(R_T, origin, mid_rad, half_rad)``: every ray of ``a:b`` leaves ``origin`` with
        an azimuth within ``half_rad`` of ``mid_rad`` in the frame ``R_T`` turns world
        vectors into (any elevation); the moving geoms are not cast for rays whose wedge
        meets none of their bounding spheres (:meth:`_moving_runs`); -1: no such bound.

        The moving geoms: while none of them moves, rays wait for :meth:`flush` and
        are cast against the moving geoms' BVH; while one moves, the slice is cast
        against the moving geoms now with ``mj_multiRay`` itself (``flg_static = 0``:
        the same numbers as the mujoco backend, no BVH rebuilt every tick); once they
        have stood still for :data:`_REST_TICKS` ticks the BVH is rebuilt at the new pose.

        The overlap: with ``threads >= 2`` (and the probe's verdict, :meth:`_probe`), the
        rays recorded when a scan is half and seven eighths done (:data:`_OVERLAP_AT`)
        are handed to a worker thread, which casts them while the simulation goes on (the
        kernel holds no GIL): against the moving geoms' BVH those waiting for it (into
        ``bufs``: rows no other thread writes then), and against the static BVH into
        buffers of their own, merged into ``bufs`` at :meth:`flush`: nearest wins, the
        moving geoms' hit among equals, as when the static geoms were cast after the
        moving ones (the same scans for any number of threads). A tool that edits the
        static geoms' poses must do so between scans (they are checked when a scan
        starts).
        """
        if a == 0:  # a new scan
            self._start_scan(bufs)
        self._add_wedge(a, b, wedge)
        self._record_moving(a, b, bufs, fill_dirs)
        n = len(bufs[0])
        if self.overlap and b < n and b >= self._handoff_at(n):
            fill_dirs(b)
            moving = None
            pa, pb = self._pending
            if pb > pa and self._moving is not None:  # fired at the BVH's pose: cast there
                moving, self._pending = (self._moving, self._moving_runs(pa, pb)), (0, 0)
                self.moving_handoffs += 1
            job = (moving, self._static_from, b, bufs)
            self._futures.append(_pool(1).submit(self._cast_batch, *job))
            self.static_handoffs += 1
            self._static_from = b

    def _handoff_at(self, n: int) -> int:
        """The ray count at which the next batch is handed over (past the scan: none)."""
        for f in _OVERLAP_AT:
            at = int(f * n)
            if at > self._static_from:
                return at
        return n + 1

    def _cast_batch(self, moving, a: int, b: int, bufs: tuple[np.ndarray, ...]) -> None:
        """On the worker: the moving geoms' waiting rays (``(set, pa, pb)`` or None) into
        ``bufs`` (rows no other thread writes now), then rays ``a:b`` against the static
        geoms into the side buffers."""
        if moving is not None:
            gs, runs = moving
            o, d, gid, dist, nrm, cos = bufs
            for pa, pb in runs:
                gs.cast(o, d, dist, gid, cos, nrm, pa, pb, skip_above=True, stride=self.ray_stride)
        self._cast_static(a, b, bufs)

    def _start_scan(self, bufs: tuple[np.ndarray, ...]) -> None:
        self._wait_static()  # a scan abandoned half way (scan_now between on_ticks)
        self._w_a.clear()
        self._w_b.clear()
        self._w_k.clear()
        _, _, gid, dist, nrm, _ = bufs
        dist[:], gid[:], nrm[:] = -1.0, -1, 0.0
        self._check_static()
        n = len(dist)
        if self._side is None or len(self._side[0]) != n:
            self._side = (np.zeros(n), np.zeros(n, np.int32), np.zeros(n), np.zeros((n, 3)))
        self._static_from = 0

    def _cast_static(self, a: int, b: int, bufs: tuple[np.ndarray, ...], threads: int = 1):
        """Rays ``a:b`` against the static geoms, into the side buffers."""
        o, d = bufs[:2]
        sd, sg, sc, sn = self._side
        sd[a:b], sg[a:b], sn[a:b] = -1.0, -1, 0.0
        self._static.cast(o, d, sd, sg, sc, sn, a, b, threads=threads, stride=self.ray_stride)

    def _probe(self, cast_s: float) -> None:
        """Decides the overlap from the first scans' serial casts at their ends (the
        resting cones' and the static geoms': what the worker would take over; the scans
        are the same either way, only the time differs)."""
        self._probe_s.append(cast_s)
        timed = self._probe_s[_PROBE_SKIP:]  # (the first scan: cold caches, first builds)
        if len(timed) >= _PROBE_SCANS:
            self.overlap = sorted(timed)[len(timed) // 2] >= _OVERLAP_MIN_S

    def _wait_static(self) -> None:
        for f in self._futures:
            f.result()
        self._futures.clear()

    def _record_moving(self, a: int, b: int, bufs, fill_dirs) -> None:
        """The moving geoms' part of :meth:`record`."""
        if len(self.moving_geoms) and not self._resting():
            pose = self._moving_pose_now()
            if self._moving is None or not np.array_equal(pose, self._moving_pose):
                self._flush_pending(bufs, fill_dirs)  # fired at the BVH's pose
                still = np.array_equal(pose, self._last_pose)
                self._still = self._still + 1 if still else 0
                self._last_pose = pose
                if self._still < _REST_TICKS and self._moving is not None:
                    self._at_bvh_pose = False
                    fill_dirs(b)
                    self._multiray_moving(a, b, bufs)
                    return
                self._moving_set()
            self._at_bvh_pose = True
        pa, pb = self._pending
        self._pending = (a if pb == pa else pa, b)

    def _resting(self) -> bool:
        """The moving geoms are where their BVH has them, and all their bodies slept
        through the last step (sleeping bodies are not integrated): no pose check."""
        awake = self._moving_awake
        if awake is None:
            awake = self._awake[self._moving_trees]
        asleep = np.count_nonzero(awake) == 0  # (a few flags: 0.26 us, .any() 0.8)
        was, self._asleep = self._asleep, asleep
        return asleep and was and self._at_bvh_pose

    def _flush_pending(self, bufs, fill_dirs) -> None:
        pa, pb = self._pending
        if pb > pa:
            fill_dirs(pb)
            self._cast_moving(pa, pb, bufs)
        self._pending = (0, 0)

    def _multiray_moving(self, a: int, b: int, bufs: tuple[np.ndarray, ...]) -> None:
        """Rays ``a:b`` (one pose) against the moving geoms only, by ``mj_multiRay``."""
        o, d, gid, dist, nrm = bufs[:5]
        mujoco.mj_multiRay(
            self._model,
            self._data,
            o[a],
            d[a:b].reshape(-1),
            self._geomgroup,
            0,
            self._bodyexclude,
            gid[a:b],
            dist[a:b],
            nrm[a:b].reshape(-1),
            b - a,
            1e30,
        )
        bufs[5][a:b] = np.abs(np.einsum("ij,ij->i", nrm[a:b], d[a:b]))
        self.multiray_slices += 1

    def _cast_moving(self, a: int, b: int, bufs: tuple[np.ndarray, ...]) -> None:
        if self._moving is not None:
            o, d, gid, dist, nrm, cos = bufs
            # Rays rising from above the cones (half the lasers) cannot hit them.
            for ra, rb in self._moving_runs(a, b):
                self._moving.cast(
                    o, d, dist, gid, cos, nrm, ra, rb, skip_above=True, stride=self.ray_stride
                )

    def _add_wedge(self, a: int, b: int, wedge: int) -> None:
        self._w_a.append(a)
        self._w_b.append(b)
        self._w_k.append(wedge if self.wedge_rows is not None else -1)

    def _moving_runs(self, a: int, b: int) -> list[tuple[int, int]]:
        """The runs of rays ``a:b`` that may meet the moving geoms: those of recorded
        batches whose wedge of azimuths (:meth:`record`) meets a geom's bounding sphere
        (:func:`~sim.sensors.lidar_kernel.wedge_hits`); the rest cannot hit them (a cast
        would leave their rows as they are). All of ``a:b`` where the batches do not
        tile it or a geom has no sphere."""
        spheres = self._moving.spheres if self._moving is not None else None
        i0 = bisect.bisect_left(self._w_a, a)
        i1 = i0
        while i1 < len(self._w_b) and self._w_b[i1] <= b:
            i1 += 1
        tiled = i1 > i0 and self._w_a[i0] == a and self._w_b[i1 - 1] == b
        if spheres is None or not tiled or self.wedge_rows is None:
            return [(a, b)]
        if len(self._w_hits) < i1 - i0:
            self._w_hits = np.zeros(2 * (i1 - i0), bool)
        hits = self._w_hits[: i1 - i0]
        rows = np.array(self._w_k[i0:i1], np.int64)
        lidar_kernel.wedge_hits(*self.wedge_rows, rows, *spheres, hits)
        runs: list[tuple[int, int]] = []
        for i, hit in enumerate(hits.tolist(), i0):
            if not hit:
                self.moving_culled += 1
            elif runs and runs[-1][1] == self._w_a[i]:
                runs[-1] = (runs[-1][0], self._w_b[i])
            else:
                runs.append((self._w_a[i], self._w_b[i]))
        return runs

    def flush(self, n: int, bufs: tuple[np.ndarray, ...], cutoff: float, fill_dirs) -> None:
        """Casts the recorded rays ``0:n``: the moving geoms for those not yet cast, the
        static geoms for those not handed over yet, waits for the worker's, merges;
        ``mj_multiRay``'s outputs in ``bufs``."""
        fill_dirs(n)
        # a whole scan cast here, serially: its time is what the overlap would move
        probe = self.overlap is None and self._static_from == 0 and n > 0
        t0 = time.perf_counter()
        pa, pb = self._pending
        if pb > pa:
            self._cast_moving(pa, pb, bufs)
        self._pending = (0, 0)
        o, d, gid, dist, nrm, cos = bufs
        # nothing handed to the worker: the static geoms cast into the scan buffers after
        # the moving ones, which is what the merge of their own buffers gives (the
        # nearest, the moving geoms' hit among equals: each cast keeps only strictly
        # nearer hits), without the merge (0.2 ms of a busy_street scan) and the resets
        direct = self._static_from == 0 and not self._futures
        if n > self._static_from:
            # split only where the cast is worth a hand-off (the overlap's criterion)
            split = self.threads if self.overlap else 1
            if direct:
                self._static.cast(o, d, dist, gid, cos, nrm, 0, n, threads=split,
                                  stride=self.ray_stride)  # fmt: skip
            else:
                self._cast_static(self._static_from, n, bufs, threads=split)
        if probe:
            self._probe(time.perf_counter() - t0)
        self._static_from = n
        self._wait_static()
        if not direct:
            lidar_kernel.merge(dist, gid, cos, nrm, *self._side, 0, n)
        lidar_kernel.cut(dist, gid, nrm, 0, n, float(cutoff))
