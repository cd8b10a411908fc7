"""
The papers' temporal range image: one revolution as a 16-row image of 7D records.

Each pixel (layer = ring, column = azimuth bin) holds x, y, z, intensity, azimuth, layer and
the scene number (revolution counter). With dual returns two points share a pixel; the image
keeps the nearer one and every point keeps its own (row, column), so neighbour look-ups work
for all points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LAYERS = 16


@dataclass
class RangeImage:
    """
    A revolution projected into the range image.

    Per point (N,): ``valid`` (finite and inside the range limits), ``finite``, ``row``
    (ring, int16), ``col`` (azimuth bin, int32), ``pixel`` (int64 flat pixel, row * W + col;
    row 0 for invalid points), ``azimuth_rad`` (float32, atan2(y, x)), ``range_xy_m``
    (horizontal range, float32). Per pixel (16, W): ``index`` (int64 point index, -1 where
    no return; int64 because gathers by int32 indices are several times slower);
    :func:`record_image` builds the 7D record (16, W, 7) from it. ``index_padded`` (17, W):
    ``index`` (its first 16 rows) and a row of -1 above, so that the pixel one ring up is
    looked up without a bounds test (``index_padded.reshape(-1)[pixel + W]``). ``n_bad``
    counts NaN/inf points.
    """

    valid: np.ndarray
    finite: np.ndarray
    row: np.ndarray
    col: np.ndarray
    azimuth_rad: np.ndarray
    range_xy_m: np.ndarray
    index: np.ndarray
    n_bad: int
    scene: int
    width: int
    pixel: np.ndarray | None = None
    index_padded: np.ndarray | None = None


def project(
    xyz: np.ndarray,
    intensity: np.ndarray,
    ring: np.ndarray,
    *,
    azimuth_resolution_deg: float,
    min_range_m: float,
    max_range_m: float,
    scene: int = 0,
) -> RangeImage:
    """
    Project points (xyz (N, 3) float32, sensor frame) into the range image.

    ``ring`` (N,) is the laser ring by elevation (0 lowest). Invalid points (NaN/inf, out of
    range, ring out of 0..15) get ``valid`` False and are not placed in the image.
    """
    n = xyz.shape[0]
    width = int(round(360.0 / azimuth_resolution_deg))
    # (An (N, 3) view with contiguous columns, xyz = cols.T, makes all of this faster.)
    x, y, z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    # sqrt of the squares, not np.hypot (ten times slower on float32 here).
    r_xy = np.sqrt(x * x + y * y)
    rng2 = r_xy * r_xy + z * z
    # A finite squared range means finite coordinates: only where it is not (NaN/inf, or
    # an overflow) are the coordinates themselves tested.
    finite = np.isfinite(rng2)
    n_bad = 0
    if not finite.all():
        finite = np.isfinite(x) & np.isfinite(y) & np.isfinite(z)
        n_bad = int(n - np.count_nonzero(finite))
    if n_bad:
        x = np.where(finite, x, 0.0).astype(np.float32)
        y = np.where(finite, y, 0.0).astype(np.float32)
        z = np.where(finite, z, 0.0).astype(np.float32)
        r_xy = np.sqrt(x * x + y * y)
        rng2 = r_xy * r_xy + z * z
    ring = ring.astype(np.int16, copy=False)
    valid = finite & (rng2 >= np.float32(min_range_m) ** 2) \
        & (rng2 <= np.float32(max_range_m) ** 2) & (ring.view(np.uint16) < LAYERS)
    az = np.arctan2(y, x)
    # Truncation towards zero, then negative bins wrapped (an add, not an integer modulo:
    # the sign bit spread by the shift masks the width in).
    col = (az * np.float32(width / (2.0 * np.pi))).astype(np.int32)
    col += (col >> 31) & np.int32(width)
    padded = np.full((LAYERS + 1, width), -1, dtype=np.int64)
    index = padded[:LAYERS]
    flat = index.reshape(-1)
    all_valid = bool(valid.all())
    row = ring if all_valid else np.where(valid, ring, 0).astype(np.int16)
    # In int32 (16 rows of a few thousand columns), widened once.
    pixel = row * np.int32(width)
    pixel += col
    pixel = pixel.astype(np.int64)
    vi = np.arange(n) if all_valid else valid.nonzero()[0]
    if vi.size:
        pix = pixel if all_valid else pixel[vi]
        flat[pix] = vi
        if np.count_nonzero(flat >= 0) < 0.9 * vi.size:
            # Many shared pixels: a dual-return revolution. The nearer return of each pair is
            # the one left in the pixel: per-pixel minimum range (no sort of all points).
            best = np.full(LAYERS * width, np.inf, dtype=np.float32)
            rv = rng2 if all_valid else rng2[vi]  # (vi is every index: no gather)
            np.minimum.at(best, pix, rv)
            near = (rv <= best[pix]).nonzero()[0]
            flat[pix[near]] = near if all_valid else vi[near]
    return RangeImage(valid=valid, finite=finite, row=row, col=col,
                      azimuth_rad=az.astype(np.float32, copy=False),
                      range_xy_m=r_xy.astype(np.float32, copy=False), index=index,
                      n_bad=n_bad, scene=scene, width=width, pixel=pixel,
                      index_padded=padded)


def neighbour(ri: RangeImage, drow: int) -> np.ndarray:
    """Index of the point in the pixel ``drow`` rows above each point (-1 if none)."""
    rows = ri.row.astype(np.int32) + drow
    inside = ri.valid & (rows >= 0) & (rows < LAYERS)
    out = np.full(ri.row.shape[0], -1, dtype=np.int32)
    out[inside] = ri.index[rows[inside], ri.col[inside]]
    return out


def _image(ri: RangeImage) -> np.ndarray:
    img = np.full((LAYERS, ri.width, 7), np.nan, dtype=np.float32)
    img[..., 5] = np.arange(LAYERS, dtype=np.float32)[:, None]
    img[..., 6] = ri.scene
    return img


def record_image(ri: RangeImage, xyz: np.ndarray, intensity: np.ndarray) -> np.ndarray:
    """The full 7D record image (16, W, 7) float32: x, y, z, intensity, azimuth, layer, scene."""
    img = _image(ri)
    have = ri.index >= 0
    idx = ri.index[have]
    img[have, 0:3] = xyz[idx]
    img[have, 3] = intensity[idx]
    img[have, 4] = ri.azimuth_rad[idx]
    img[~have, 5] = np.nan
    img[~have, 6] = np.nan
    return img
