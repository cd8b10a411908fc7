"""
Vectorised ray casting against the scene's primitives (pure numpy).

Rays are ``o`` (N, 3) origins and ``d`` (N, 3) unit directions in the site frame. Primitive
parameters broadcast against the rays: shape (K, ...) for K primitives shared by every ray, or
(N, K, ...) when each ray sees the primitive at its own firing time (moving objects). Every
function returns ``t`` (N, K): the distance along the ray to the first surface hit in front of the
origin, ``inf`` where the ray misses.
"""

from __future__ import annotations

import numpy as np

INF = np.inf


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def ray_plane(o: np.ndarray, d: np.ndarray, z0: float, slope_x: float = 0.0,
              slope_y: float = 0.0) -> np.ndarray:
    """Distance to the plane ``z = z0 + slope_x x + slope_y y`` (N,), inf when missed."""
    num = z0 + slope_x * o[:, 0] + slope_y * o[:, 1] - o[:, 2]
    den = d[:, 2] - slope_x * d[:, 0] - slope_y * d[:, 1]
    with np.errstate(divide='ignore', invalid='ignore'):
        t = num / den
    return np.where(t > 1e-6, t, INF)


def ray_capsules(o: np.ndarray, d: np.ndarray, p0: np.ndarray, p1: np.ndarray,
                 radius: np.ndarray) -> np.ndarray:
    """
    Distance to capsules (segment p0–p1 swept by a sphere of ``radius``), shape (N, K).

    ``p0``, ``p1``: (K, 3) or (N, K, 3); ``radius``: (K,). Analytic: the infinite cylinder
    first, then the end spheres where the cylinder hit falls outside the segment.
    """
    o = o[:, None, :]
    d = d[:, None, :]
    ba = p1 - p0
    oa = o - p0
    baba = _dot(ba, ba)
    bard = _dot(ba, d)
    baoa = _dot(ba, oa)
    rdoa = _dot(d, oa)
    oaoa = _dot(oa, oa)
    r2 = radius * radius
    a = baba - bard * bard
    b = baba * rdoa - baoa * bard
    c = baba * oaoa - baoa * baoa - r2 * baba
    h = b * b - a * c
    with np.errstate(divide='ignore', invalid='ignore'):
        t_body = (-b - np.sqrt(np.maximum(h, 0.0))) / a
    y = baoa + t_body * bard
    body_ok = (h >= 0) & (a > 1e-12) & (y > 0) & (y < baba) & (t_body > 0)
    # End spheres: the nearer of the two caps (both tested; cheap and order-free).
    t_caps = np.full(h.shape, INF)
    for oc in (oa, o - p1):
        bb = _dot(d, oc)
        cc = _dot(oc, oc) - r2
        hh = bb * bb - cc
        tc = -bb - np.sqrt(np.maximum(hh, 0.0))
        t_caps = np.where((hh >= 0) & (tc > 0) & (tc < t_caps), tc, t_caps)
    return np.where(body_ok, t_body, t_caps)


def _box_local(o: np.ndarray, d: np.ndarray, centre: np.ndarray, yaw: np.ndarray):
    c = np.cos(yaw)
    s = np.sin(yaw)
    rel = o[:, None, :] - centre
    lo = np.stack([c * rel[..., 0] + s * rel[..., 1], -s * rel[..., 0] + c * rel[..., 1],
                   rel[..., 2]], axis=-1)
    dd = d[:, None, :]
    ld = np.stack([c * dd[..., 0] + s * dd[..., 1], -s * dd[..., 0] + c * dd[..., 1],
                   np.broadcast_to(dd[..., 2], lo.shape[:-1])], axis=-1)
    return lo, ld


def _slabs(lo: np.ndarray, ld: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # a direction component of exactly 0 becomes tiny: the slab test stays finite and exact
    ld = np.where(np.abs(ld) < 1e-12, 1e-12, ld)
    inv = 1.0 / ld
    t1 = (-half - lo) * inv
    t2 = (half - lo) * inv
    near = np.minimum(t1, t2)
    far = np.maximum(t1, t2)
    tmin = np.maximum(np.maximum(near[..., 0], near[..., 1]), near[..., 2])
    tmax = np.minimum(np.minimum(far[..., 0], far[..., 1]), far[..., 2])
    return tmin, tmax


def ray_boxes(o: np.ndarray, d: np.ndarray, centre: np.ndarray, half: np.ndarray,
              yaw: np.ndarray) -> np.ndarray:
    """
    Distance to solid boxes rotated by ``yaw`` about z, shape (N, K).

    ``centre`` (K, 3) or (N, K, 3); ``half`` (K, 3) half sizes; ``yaw`` (K,) or (N, K). A ray
    starting inside a box does not hit it (the sensor is never inside a solid).
    """
    lo, ld = _box_local(o, d, centre, yaw)
    tmin, tmax = _slabs(lo, ld, half)
    return np.where((tmax >= tmin) & (tmin > 1e-6), tmin, INF)


def ray_box_exit(o: np.ndarray, d: np.ndarray, centre: np.ndarray, half: np.ndarray,
                 yaw: float) -> np.ndarray:
    """
    Distance at which a ray leaves a box it is inside (N,): the inner walls of a room or pit.

    Rays whose origin is outside get the far side of the box too (used for rays that already
    entered through an opening).
    """
    lo, ld = _box_local(o, d, np.asarray(centre, float)[None, :],
                        np.asarray([yaw], float))
    tmin, tmax = _slabs(lo, ld, np.asarray(half, float)[None, :])
    return np.where(tmax > 1e-6, tmax, INF)[:, 0]


