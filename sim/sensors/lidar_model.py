"""The VLP-16's sensor model after the cast, compiled (numba): returns in range, dropout
probability, range and intensity noise, intensity, points and labels, one loop each.

The formulas are :mod:`sim.sensors.lidar`'s (its module doc), with numpy's operations in
numpy's order, so the clouds are the ones the vectorised version made, bit for bit; the
random draws stay with the caller (numpy's generator), in the same order and sizes.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}


@njit(**_JIT)
def intensity1(refl, cos_inc, range_m, range_falloff_m, noise):
    """Calibrated reflectivity of one return, as a float already rounded (0-255)."""
    fall = 1.0 / (1.0 + (range_m / range_falloff_m) ** 2)
    if refl > 100.0:
        v = 101.0 + (refl - 101.0) * np.power(cos_inc, 0.3) * fall
        return np.rint(min(max(v + noise, 101.0), 255.0))
    out = refl * cos_inc
    out *= fall
    out += noise
    return np.rint(min(max(out, 0.0), 100.0))


@njit(**_JIT)
def intensities(refl, cos_inc, range_m, range_falloff_m, noise):
    """:func:`intensity1` of each return, uint8."""
    out = np.empty(len(refl), np.uint8)
    for j in range(len(refl)):
        out[j] = np.uint8(intensity1(refl[j], cos_inc[j], range_m[j], range_falloff_m, noise[j]))
    return out


@njit(**_JIT)
def returns(geom_id, dist, cos, range_min_m, range_max_m, dropout_k_refl, dropout):
    """The rays that returned within range (indices), and with ``dropout`` each one's
    probability of being reported, ``1 - exp(-k R_eff cos / max(r, 0.1)^2)``."""
    n = 0
    idx = np.empty(len(dist), np.int64)
    for i in range(len(dist)):
        if geom_id[i] >= 0 and dist[i] >= range_min_m and dist[i] <= range_max_m:
            idx[n] = i
            n += 1
    idx = idx[:n].copy()
    p = np.empty(n if dropout else 0)
    if dropout:
        for j in range(n):
            i = idx[j]
            snr = dropout_k_refl[geom_id[i]] * cos[i]
            snr /= max(dist[i], 0.1) ** 2
            # 1 - e^-40 rounds to 1.0 (e^-40 ~ 4e-18 is below half an ulp of 1), as does
            # expm1 of anything beyond: the same p for a quarter to half of the returns
            # without the call (slalom_10's 14,400 returns: 151 -> 140 us)
            p[j] = 1.0 if snr > 40.0 else -np.expm1(-snr)
    return idx, p


@njit(**_JIT)
def kept(idx, u, p):
    """``idx[u < p]``: the returns the dropout draw ``u`` keeps."""
    out = np.empty(len(idx), np.int64)
    n = 0
    for j in range(len(idx)):
        if u[j] < p[j]:
            out[n] = idx[j]
            n += 1
    return out[:n].copy()


@njit(**_JIT)
def points(
    idx, dist, cos, geom_id, z_range, z_intensity, std_range_m, std_intensity,
    range_falloff_m, reflectivity, dirs_lidar, ring, t_s, cone_index, prop_index,
):  # fmt: skip
    """The cloud's arrays for the returns ``idx``: float32 points (range plus
    ``std_range_m * z_range``), uint8 intensity (noise ``std_intensity * z_intensity``),
    ring, fire time and the geom, cone and prop labels."""
    n = len(idx)
    xyz = np.empty((n, 3), np.float32)
    inten = np.empty(n, np.uint8)
    ring_out = np.empty(n, ring.dtype)
    t_out = np.empty(n, t_s.dtype)
    g_out = np.empty(n, np.int32)
    cone = np.empty(n, cone_index.dtype)
    prop = np.empty(n, prop_index.dtype)
    for j in range(n):
        i = idx[j]
        g = geom_id[i]
        r = dist[i] + std_range_m * z_range[j]
        noise = std_intensity * z_intensity[j]
        inten[j] = np.uint8(intensity1(reflectivity[g], cos[i], r, range_falloff_m, noise))
        for k in range(3):
            xyz[j, k] = np.float32(dirs_lidar[i, k] * r)
        ring_out[j], t_out[j], g_out[j] = ring[i], t_s[i], g
        cone[j], prop[j] = cone_index[g], prop_index[g]
    return xyz, inten, ring_out, t_out, g_out, cone, prop
