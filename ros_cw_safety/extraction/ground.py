"""
Ground: the papers' major horizontal plane (robust fit) and local ground that follows a site.

1. Major plane: MSAC over point triples drawn from the band around the prior plane (sensor
   height and tilt, then the previous revolution's plane), refined by least squares (PCA) on
   the inliers; between MSAC rounds (every ``refit_revolutions`` + 1) the previous plane is
   only refined, while it keeps most of its inliers. It fixes "up" and the reference height
   ``h`` of every point.
2. Range-image slope criterion: a point joined to its ring neighbour in the same column by a
   segment steeper than ``vertical_angle_deg`` lies on an object surface (a person, a wall, a
   truck side), not on the ground, unless it is the foot of that segment on flat ground.
   A foot sunk below the ground its column ran in on, whose steep side rises above that
   ground, is a person standing in a pit seen over its near edge (a pit's wall never rises
   above its edge); so is its ring's run of sunk returns at the same range beside it.
3. Local ground: concentric polar cells (as Patchwork++'s zones); in each cell a plane is fitted
   to the lowest points (seeds) and refitted on its inliers. Flat cells are joined to their
   neighbours when the height change (beyond what the cells' own slopes predict) is a small
   step or a gentle change of slope; a joined group is ground
   when it contains a cell at or below the major plane (pits are ground; object tops are
   not, because nothing links them to the ground but a steep side).
   Wall feet (the lowest return of a hoarding or a cabin seen across the ground before it,
   anywhere up to a ring spacing above that ground: the foot of a rising steep segment
   supported by a flat one) are not ground patches: a cell made mostly of them is ground only
   when level (within 5 cm) with the plane of the nearest ground cell inward along its sector
   (the ground running up to a wall is a foot too).
4. A point is ground when it lies within ``ground_threshold_m`` of its cell's plane (or of an
   adjacent ground cell's plane, for cells that straddle an edge); a wall foot within 5 cm.

Heights are along the major-plane normal; horizontal positions are the sensor's x, y (the
scanner's tilt on a machine is a few degrees, so cos(tilt) ~ 1 in the cell geometry).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from ros_cw_safety.extraction.clustering import components
from ros_cw_safety.extraction.config import GroundConfig
from ros_cw_safety.extraction.range_image import RangeImage

_MAX_VERTICAL_FRACTION = 0.7
_NEIGHBOUR_BAND_M = 1.0
# Cells mostly of wall feet are not ground patches; a foot is ground within this of a plane.
_FOOT_FRACTION = 0.5
_FOOT_LEVEL_M = 0.05
# A foot this far below the ground its column runs in on is sunk (in a pit); a run of sunk
# returns along a ring within these of each other is one surface.
_SUNK_M = 0.05
_SUNK_SPAN_M = 4.0
_SUNK_BASE_M = 0.3
_SUNK_RUN_DR_M = 0.15
_SUNK_RUN_DH_M = 0.1
_SUNK_RUN_COLUMNS = 48  # 0.6 m at 3.6 m (0.2 deg columns)


@dataclass(frozen=True)
class Plane:
    """A plane n . p + d = 0 with the unit normal ``n`` pointing up; height = n . p + d."""

    normal: np.ndarray
    d: float

    def height(self, xyz: np.ndarray) -> np.ndarray:
        """Signed height (N,) of points (N, 3) above the plane, m."""
        n = self.normal.astype(xyz.dtype)
        # Element-wise: BLAS gemv on (N, 3) is slower than three fused multiply-adds.
        return xyz[:, 0] * n[0] + xyz[:, 1] * n[1] + xyz[:, 2] * n[2] + xyz.dtype.type(self.d)

    @property
    def tilt_deg(self) -> float:
        """Angle between the plane normal and the sensor's z axis."""
        return float(np.degrees(np.arccos(np.clip(self.normal[2], -1.0, 1.0))))


def prior_plane(cfg: GroundConfig) -> Plane:
    """The configured prior: ground ``sensor_height_m`` below, tilted by roll and pitch."""
    roll, pitch = np.radians(cfg.prior_roll_deg), np.radians(cfg.prior_pitch_deg)
    # Ground normal seen from a sensor rolled/pitched by (roll, pitch): R^T e_z.
    n = np.array([-np.sin(pitch), np.sin(roll) * np.cos(pitch), np.cos(roll) * np.cos(pitch)])
    return Plane(normal=n / np.linalg.norm(n), d=float(cfg.sensor_height_m))


@dataclass
class GroundResult:
    """
    Ground of one revolution.

    Per point (N,): ``is_ground`` bool, ``noise`` bool (far below the local ground),
    ``vertical`` bool (on a steep range-image segment), ``height_m`` float32 (along the
    major-plane normal), ``above_ground_m`` float32 (height above the local ground), ``cell``
    int64. Per cell: ``cell_ground_m`` (R*S,) float32, local ground height (filled under
    objects from the nearest ground cell of the sector). ``plane`` is the major plane;
    ``plane_fitted`` False when the revolution did not support a fit (the prior was used).
    """

    plane: Plane
    plane_fitted: bool
    plane_inliers: int
    is_ground: np.ndarray
    noise: np.ndarray
    vertical: np.ndarray
    height_m: np.ndarray
    above_ground_m: np.ndarray
    cell: np.ndarray
    cell_ground_m: np.ndarray
    n_ground_cells: int

    def ground_height_at(self, x: np.ndarray, y: np.ndarray, grid: PolarGrid) -> np.ndarray:
        """Local ground height (major-plane heights) at horizontal positions x, y."""
        return self.cell_ground_m[grid.cell_of(x, y)]


class PolarGrid:
    """Concentric rings x azimuth sectors; cell = ring * sectors + sector."""

    def __init__(self, radial_edges_m: tuple[float, ...], sectors: int) -> None:
        self.edges = np.asarray(radial_edges_m, dtype=np.float32)
        self.rings = len(radial_edges_m) - 1
        self.sectors = int(sectors)
        self.n_cells = self.rings * self.sectors
        k = np.arange(self.n_cells)
        # Adjacent pairs: outward along a sector and sideways around a ring (wrapping).
        outward = k[: (self.rings - 1) * self.sectors]
        around = k
        self.pairs = (
            np.concatenate([outward, around]),
            np.concatenate([outward + self.sectors,
                            (around // self.sectors) * self.sectors
                            + (around % self.sectors + 1) % self.sectors]),
        )
        # The four neighbours of each cell (out, in, left, right; out/in clamped at the edge).
        ring, sec = k // self.sectors, k % self.sectors
        s = self.sectors
        self.neighbours = (np.minimum(ring + 1, self.rings - 1) * s + sec,
                           np.maximum(ring - 1, 0) * s + sec,
                           ring * s + (sec + 1) % s, ring * s + (sec - 1) % s)
        self.neighbour_table = np.stack(self.neighbours)
        # Cells in sector-major order (for _fill): position and each sector's first position.
        self.sector_major_pos = np.arange(self.n_cells)
        self.sector_major_first = (self.sector_major_pos // self.rings) * self.rings
        # Ring look-up table (searchsorted over the edges is 20x slower per point). When every
        # edge is a multiple of a power of two q (the default edges: of 0.5 m), range / q is
        # exact and each bin of q lies inside one ring: one gather is the exact ring.
        # Otherwise bins of half the narrowest ring hold at most one edge, so the bin's ring,
        # corrected by one comparison either way, is the exact ring.
        e = self.edges
        e64 = e.astype(np.float64)
        self._exact_q = None
        for k in range(6, -11, -1):
            q = 2.0 ** k
            if np.all(np.mod(e64, q) == 0.0) and e64[-1] / q + 2 <= 1 << 16:
                self._exact_q = q
                break
        self._lo = np.concatenate([[-np.inf], e[1:-1]]).astype(np.float32)
        self._hi = np.concatenate([e[1:-1], [np.inf]]).astype(np.float32)
        q = self._exact_q or float(np.min(np.diff(e64))) / 2.0
        n_bins = int(np.ceil(float(e[-1]) / q)) + 2 if q > 0 else 1 << 30
        self._lut = None
        if n_bins <= 1 << 16:
            lower = (np.arange(n_bins) * q).astype(np.float32)
            ring = np.clip(np.searchsorted(e, lower, side='right') - 1, 0, self.rings - 1)
            self._lut = ring.astype(np.int64)
            self._lut32 = ring.astype(np.int32)
            # The ring's first cell (ring * sectors), for the exact look-up.
            self._lut_cell32 = (ring * self.sectors).astype(np.int32)
            self._inv_q = np.float32(1.0 / q)
            # Ranges beyond the table (and NaN, by fmin) fall in its last bin: the last ring.
            self._cap = np.float32((n_bins - 1) * q)

    def cells(self, range_xy: np.ndarray, azimuth: np.ndarray) -> np.ndarray:
        """Cell (N,) int64 of points by horizontal range (>= 0) and azimuth (rad)."""
        s = self.sectors
        # Truncation towards zero, negative sectors wrapped (an add, not an integer modulo);
        # int32 arithmetic (float to int64 conversion is three times slower).
        sector = (azimuth * (s / (2.0 * np.pi))).astype(np.int32)
        sector += (sector >> 31) & np.int32(s)  # + s where negative (the sign bit's mask)
        if self._exact_q is not None:
            # np.take on int32 indices: 0.7 of a fancy-index gather here.
            q = np.fmin(range_xy, self._cap)
            q *= self._inv_q
            cell = self._lut_cell32.take(q.astype(np.int32))
            cell += sector
            return cell.astype(np.int64)
        if self._lut is None:
            ring = np.searchsorted(self.edges, range_xy, side='right').astype(np.int64) - 1
            np.clip(ring, 0, self.rings - 1, out=ring)
        else:
            b = (range_xy * self._inv_q).astype(np.int64)
            np.minimum(b, self._lut.shape[0] - 1, out=b)
            ring = self._lut[b]
            ring += range_xy >= self._hi[ring]
            ring -= range_xy < self._lo[ring]
        return ring * s + sector

    def cell_of(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Cell of horizontal positions."""
        x, y = np.asarray(x), np.asarray(y)
        return self.cells(np.sqrt(x * x + y * y), np.arctan2(y, x))


def _cell_planes(cell: np.ndarray, x: np.ndarray, y: np.ndarray, h: np.ndarray, n_cells: int,
                 reg: float) -> tuple[np.ndarray, ...]:
    """Per-cell ridge least-squares plane h = mz + a (x - mx) + b (y - my) and its rms."""
    # Raw sums in float64 (bincount's accumulator): one pass per moment, no gathers; the
    # inputs cast once (bincount would cast float32 weights on every call).
    x, y, h = (v.astype(np.float64) for v in (x, y, h))
    cnt = np.bincount(cell, minlength=n_cells).astype(np.float64)
    safe = np.maximum(cnt, 1.0)
    sx = np.bincount(cell, x, n_cells)
    sy = np.bincount(cell, y, n_cells)
    sz = np.bincount(cell, h, n_cells)
    mx, my, mz = sx / safe, sy / safe, sz / safe
    sxx = np.bincount(cell, x * x, n_cells) - sx * mx
    sxy = np.bincount(cell, x * y, n_cells) - sx * my
    syy = np.bincount(cell, y * y, n_cells) - sy * my
    sxz = np.bincount(cell, x * h, n_cells) - sx * mz
    syz = np.bincount(cell, y * h, n_cells) - sy * mz
    szz = np.bincount(cell, h * h, n_cells) - sz * mz
    lam = reg * cnt + 1e-9
    aa, cc = sxx + lam, syy + lam
    det = aa * cc - sxy * sxy
    a = (cc * sxz - sxy * syz) / det
    b = (aa * syz - sxy * sxz) / det
    rss = szz - 2.0 * (a * sxz + b * syz) + a * a * sxx + 2.0 * a * b * sxy + b * b * syy
    rms = np.sqrt(np.maximum(rss, 0.0) / safe)
    return cnt, mx, my, mz, a, b, rms


def _least_spread_normal(s: np.ndarray) -> np.ndarray | None:
    """
    Unit eigenvector of the smallest eigenvalue of a symmetric 3 x 3 scatter matrix.

    In closed form (eigenvalues by the trigonometric method, the vector as the longest cross
    product of two rows of s - lambda I): np.linalg.eigh on a 3 x 3 costs 10-70 us a call in
    the pipeline (LAPACK's code cold), this a few. It agrees with eigh to ~1e-15; None when
    the two smallest eigenvalues are closer than 1e-6 of the largest (acos near +-1 keeps
    only half the digits, so a smaller gap is not resolved; the caller falls back to eigh).
    """
    (a00, a01, a02), (_, a11, a12), (_, _, a22) = s.tolist()
    q = (a00 + a11 + a22) / 3.0
    b00, b11, b22 = a00 - q, a11 - q, a22 - q
    p = math.sqrt((b00 * b00 + b11 * b11 + b22 * b22
                   + 2.0 * (a01 * a01 + a02 * a02 + a12 * a12)) / 6.0)
    if not p > 0.0:
        return None
    det = b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02) \
        + a02 * (a01 * a12 - b11 * a02)
    phi = math.acos(min(max(det / (2.0 * p * p * p), -1.0), 1.0)) / 3.0
    lam1 = q + 2.0 * p * math.cos(phi)
    lam3 = q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
    if not (3.0 * q - lam1 - lam3) - lam3 > 1e-6 * abs(lam1):
        return None
    r0, r1, r2 = (a00 - lam3, a01, a02), (a01, a11 - lam3, a12), (a02, a12, a22 - lam3)
    best, best_n2 = None, 0.0
    for u, v in ((r0, r1), (r0, r2), (r1, r2)):
        c = (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])
        n2 = c[0] * c[0] + c[1] * c[1] + c[2] * c[2]
        if n2 > best_n2:
            best, best_n2 = c, n2
    if best is None:
        return None
    return np.array(best) / math.sqrt(best_n2)


def _eval(cell: np.ndarray, x: np.ndarray, y: np.ndarray, c0: np.ndarray, a: np.ndarray,
          b: np.ndarray) -> np.ndarray:
    """Cell planes h = c0 + a x + b y at points (three gathers)."""
    return c0[cell] + a[cell] * x + b[cell] * y


class GroundEstimator:
    """Major plane + local ground for successive revolutions (keeps the last plane as prior)."""

    def __init__(self, cfg: GroundConfig, seed: int = 0) -> None:
        self.cfg = cfg
        self.grid = PolarGrid(cfg.radial_edges_m, cfg.sectors)
        self._prior = prior_plane(cfg)
        self._plane = self._prior
        self._rng = np.random.default_rng(seed)
        self._tan_slope = float(np.tan(np.radians(cfg.max_slope_deg)))
        self._tan_vertical = float(np.tan(np.radians(cfg.vertical_angle_deg)))
        self._tan_join = float(np.tan(np.radians(cfg.join_slope_deg)))
        self._refits_left = 0
        self._msac_inliers = 0
        self._grids = {self.grid.rings: self.grid}

    def _grid_to(self, rings: int) -> PolarGrid:
        """The grid's first ``rings`` rings as a grid of their own (cached)."""
        if rings not in self._grids:
            self._grids[rings] = PolarGrid(self.cfg.radial_edges_m[:rings + 1],
                                           self.cfg.sectors)
        return self._grids[rings]

    @property
    def plane(self) -> Plane:
        """The major plane of the last revolution (the prior before the first)."""
        return self._plane

    def reset(self) -> None:
        """Forget the previous plane (back to the configured prior)."""
        self._plane = self._prior
        self._refits_left = 0

    # --- 1. major plane --------------------------------------------------------------------
    def fit_plane(self, xyz: np.ndarray, valid: np.ndarray) -> tuple[Plane, bool, int]:
        """MSAC + least-squares refit of the major plane near the current prior."""
        cfg = self.cfg
        prior = self._plane
        n_valid = int(np.count_nonzero(valid))
        if n_valid < 3:
            return prior, False, 0
        # A strided subset (the range image order spreads it over the whole revolution), as
        # columns: arithmetic along the 3-wide rows of an (n, 3) array is several times
        # slower than on contiguous columns.
        stride = max(1, n_valid // (4 * cfg.ransac_sample_points))
        if n_valid == valid.shape[0]:
            cols = tuple(xyz[::stride].T.astype(np.float64, order='C'))
        else:
            rows = valid.nonzero()[0][::stride]
            cols = tuple(xyz[:, i].take(rows).astype(np.float64) for i in range(3))
        band = self._band(cols, prior)
        if band.size < 20 and prior is not self._prior:
            prior = self._prior
            band = self._band(cols, prior)
        if band.size < 20:
            return prior, False, 0
        step = max(1, band.size // cfg.ransac_sample_points)
        sample = tuple(c[band[::step]] for c in cols)
        step *= stride
        if self._refits_left > 0 and prior is self._plane and prior is not self._prior:
            # Between full MSAC rounds: the previous revolution's plane, refined by least
            # squares on its inliers, while it keeps most of the inliers it had.
            plane, inl = self._refine(sample, prior.normal, prior.d)
            if plane is not None and inl >= 0.7 * self._msac_inliers:
                self._refits_left -= 1
                return plane, True, inl * step
        sx, sy, sz = sample
        m = sx.shape[0]
        k = cfg.ransac_iterations
        tri = self._rng.integers(0, m, size=(k, 3))
        pts = np.stack(sample, axis=1)
        p0, p1, p2 = pts[tri[:, 0]], pts[tri[:, 1]], pts[tri[:, 2]]
        n = np.cross(p1 - p0, p2 - p0)
        norm = np.linalg.norm(n, axis=1)
        ok = norm > 1e-9
        n = n / np.where(ok, norm, 1.0)[:, None]
        n *= np.where(n @ prior.normal < 0, -1.0, 1.0)[:, None]
        cos_tilt = n @ self._prior.normal
        ok &= cos_tilt >= np.cos(np.radians(cfg.max_tilt_deg))
        # Always score the prior too, so a revolution of clutter cannot do worse than it.
        n = np.vstack([n[ok], prior.normal[None, :]])
        d = -np.einsum('ij,ij->i', n, np.vstack([p0[ok], -prior.d * prior.normal[None, :]]))
        t2 = cfg.plane_inlier_m ** 2
        # The residuals (m, K) in place, from contiguous normal components (the same operations
        # in the same order as sx n0 + sy n1 + sz n2 + d, without five fresh temporaries).
        n0, n1, n2 = (np.ascontiguousarray(n[:, i]) for i in range(3))
        res = sx[:, None] * n0
        tmp = sy[:, None] * n1
        res += tmp
        np.multiply(sz[:, None], n2, out=tmp)
        res += tmp
        res += d
        np.multiply(res, res, out=res)
        np.minimum(res, t2, out=res)
        cost = res.sum(axis=0)
        best = int(np.argmin(cost))
        plane, inliers = self._refine(sample, n[best], float(d[best]))
        if plane is None:
            return prior, False, inliers
        self._msac_inliers = inliers
        self._refits_left = cfg.refit_revolutions
        return plane, True, inliers * step

    def _band(self, cols: tuple[np.ndarray, ...], plane: Plane) -> np.ndarray:
        """Indices of the points (float64 columns) within prior_band_m of ``plane``."""
        n = plane.normal
        h = cols[0] * n[0] + cols[1] * n[1] + cols[2] * n[2] + plane.d
        return (np.abs(h) < self.cfg.prior_band_m).nonzero()[0]

    def _refine(self, sample: tuple[np.ndarray, ...], normal: np.ndarray,
                dd: float) -> tuple[Plane | None, int]:
        """Two least-squares (PCA) refits on the inliers; None when too few or too tilted."""
        cfg = self.cfg
        sx, sy, sz = sample
        inliers = 0
        prev = None
        for _ in range(2):
            r = sx * normal[0] + sy * normal[1] + sz * normal[2] + dd
            sel = (np.abs(r) < cfg.plane_inlier_m).nonzero()[0]
            inliers = sel.size
            if inliers < 10 or (prev is not None and inliers == prev.size
                                and bool((sel == prev).all())):
                break  # too few, or the same inliers again: the same fit
            prev = sel
            q = np.empty((3, inliers))
            sx.take(sel, out=q[0])
            sy.take(sel, out=q[1])
            sz.take(sel, out=q[2])
            # The mean as np.mean computes it (sum, then a division), without its overhead.
            c = q.sum(axis=1) / inliers
            q -= c[:, None]
            scatter = q @ q.T
            normal = _least_spread_normal(scatter)
            if normal is None:
                normal = np.linalg.eigh(scatter)[1][:, 0]
            normal = normal * (1.0 if normal[2] >= 0 else -1.0)
            dd = -float(normal @ c)
        if inliers < 10 or normal @ self._prior.normal < np.cos(np.radians(cfg.max_tilt_deg)):
            return None, inliers
        return Plane(normal=normal, d=dd), inliers

    # --- 2. range-image slope criterion --------------------------------------------------------
    def vertical_points(self, ri: RangeImage, x: np.ndarray, y: np.ndarray,
                        h: np.ndarray) -> np.ndarray:
        """Points on steep segments to their ring neighbours (object surfaces)."""
        return self._steep(ri, h)[0]

    def _steep(self, ri: RangeImage, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """
        Per point: on an object surface (see vertical_points), and the foot of a wall.

        A foot is the lower end of a rising steep segment that a flat segment below supports:
        the ground where a person stands, but also the lowest return of a wall or hoarding
        seen across the ground in front of it (up to a ring spacing above the ground).
        """
        # On the dense 16 x W image (one point per pixel; dual pairs share their pixel's flag).
        idx = ri.index
        have = idx >= 0
        # Pixels of one column share their azimuth (to a column width): the horizontal
        # distance between them is the difference of their horizontal ranges. (np.take
        # clips the -1 of pixels without a return to point 0, as np.maximum(idx, 0) did.)
        hi = h.take(idx, mode='clip')
        r = ri.range_xy_m.take(idx, mode='clip')
        ri_ = r * np.float32(self._tan_vertical)
        dz = hi[1:] - hi[:-1]  # segment from row k to row k + 1
        adz = np.abs(dz)
        seg = have[1:] & have[:-1]
        steep = seg & (adz > np.abs(ri_[1:] - ri_[:-1])) & (adz > 0.05)
        flat = seg & ~steep
        rows, w = idx.shape
        pix = np.zeros((rows, w), dtype=bool)
        # Upper end of a steep segment, or a lower end that nothing flat supports.
        rising = steep & (dz > 0)
        pix[1:] = rising
        pix[1:-1] |= steep[1:] & ~flat[:-1]
        pix[0] |= steep[0]
        foot = np.zeros((rows, w), dtype=bool)
        foot[1:-1] = rising[1:] & flat[:-1]
        # A point standing over a lower one two or three rings down in its column is on an
        # object too, even when the segment to the ring just below is flat (a crouching
        # person's back, the top of a box): a vertical extent in one column is not ground.
        for g in (2, 3):
            dz = hi[g:] - hi[:-g]
            pix[g:] |= have[g:] & have[:-g] & (dz > np.abs(ri_[g:] - ri_[:-g])) & (dz > 0.15)
        foot &= ~pix
        sunk = self._sunk_objects(hi, r, have, flat, foot) if rows >= 3 else None
        if sunk is not None:
            pix |= sunk
            foot &= ~pix
        # Both flags to the points by one gather (bit 0: object surface, bit 1: foot).
        code = foot.view(np.uint8) << 1
        code |= pix.view(np.uint8)
        code = code.reshape(-1)[ri.pixel]
        return (code & 1).view(bool), (code >> 1).view(bool)

    def _sunk_objects(self, hi: np.ndarray, r: np.ndarray, have: np.ndarray, flat: np.ndarray,
                      foot: np.ndarray) -> np.ndarray | None:
        """
        Pixels (16, W) of an object standing in a pit, seen over its near edge (None: none).

        A laser that passes over a pit's edge meets its far wall or what stands in it below
        the ground it crossed. A foot (see _steep) sunk below the ground its column runs in
        on (the two rings below it, extended), whose steep side rises above that ground, is
        a person's legs in the pit, not the pit: a wall of the pit never rises above its
        edge. The points beside it in its ring, sunk too and at its range, are the same legs
        (columns where the ring above missed him): a row of single returns, which alone is
        indistinguishable from the pit's side wall at that height.
        """
        # Feet are few: the lip and the steep side's top at feet first, the rings round the
        # seeds only then (most revolutions have none). Flat pixel indices: row k of the
        # (rows - 1, W) segment images is at the same index as row k of the image.
        w = hi.shape[1]
        hf, rf, ff = hi.reshape(-1), r.reshape(-1), flat.reshape(-1)
        p = foot[2:].reshape(-1).nonzero()[0] + 2 * w
        sunk, lip = self._lip(hf, rf, ff, p, w)
        # The steep side rising from a foot: the upper end of its rising segment.
        seed = p[sunk & (hf[p + w] > lip + np.float32(_SUNK_M))]
        if seed.size == 0:
            return None
        # Runs of sunk pixels along the seeds' rings at one range and height, within a
        # person's width (_SUNK_RUN_COLUMNS) of a seed; a run holding a seed is the object's.
        col = seed % w
        off = np.arange(-_SUNK_RUN_COLUMNS, _SUNK_RUN_COLUMNS + 1)
        near = np.zeros(hi.size, dtype=bool)
        near[(seed - col)[:, None] + np.minimum(np.maximum(col[:, None] + off, 0), w - 1)] = True
        q = near.nonzero()[0]
        sk, _ = self._lip(hf, rf, ff, q, w)
        sk &= have.reshape(-1)[q]
        nxt = q[1:]
        link = sk[1:] & sk[:-1] & (nxt == q[:-1] + 1) & (nxt % w != 0) \
            & (np.abs(rf[nxt] - rf[q[:-1]]) < _SUNK_RUN_DR_M) \
            & (np.abs(hf[nxt] - hf[q[:-1]]) < _SUNK_RUN_DH_M)
        run = np.concatenate([[0], (~link).cumsum()])
        hit = np.zeros(run[-1] + 1, dtype=bool)
        hit[run[np.searchsorted(q, seed)]] = True
        out = np.zeros(hi.size, dtype=bool)
        out[q[hit[run] & sk]] = True
        return out.reshape(hi.shape)

    def _lip(self, hf: np.ndarray, rf: np.ndarray, ff: np.ndarray, p: np.ndarray,
             w: int) -> tuple[np.ndarray, np.ndarray]:
        """
        At flat pixel indices ``p`` (rows >= 2 of a W-wide image): sunk below the lip, the lip.

        The lip is the ground of the column extended from the two rings below (row k from
        k - 2 and k - 1), over short flat segments only (a ring on the machine's own roof is
        'flat' to the ground 20 m off); a level extension where the ring below has no such
        support or too short a one. A pixel is sunk on a short flat segment from the ring
        below.
        """
        p1, p0 = p - w, p - 2 * w
        h1 = hf[p1]
        d0, d1 = rf[p1] - rf[p0], rf[p] - rf[p1]
        a0 = np.abs(d0)
        # A slope measured over less than a few decimetres is noise: level there.
        short0 = ff[p0] & (a0 <= np.float32(_SUNK_SPAN_M)) & (a0 >= np.float32(_SUNK_BASE_M))
        short1 = ff[p1] & (np.abs(d1) <= np.float32(_SUNK_SPAN_M))
        slope = np.where(short0, (h1 - hf[p0]) / np.where(short0, d0, np.float32(1.0)),
                         np.float32(0.0))
        np.minimum(np.maximum(slope, -self._tan_slope, out=slope), self._tan_slope, out=slope)
        lip = h1 + slope * d1
        return short1 & (hf[p] < lip - np.float32(_SUNK_M)), lip

    # --- 3./4. local ground ----------------------------------------------------------------------
    def estimate(self, xyz: np.ndarray, ri: RangeImage) -> GroundResult:
        """Ground of one revolution (xyz (N, 3) float32 in the sensor frame)."""
        cfg = self.cfg
        n_pts = xyz.shape[0]
        valid = ri.valid
        plane, fitted, n_in = self.fit_plane(xyz, valid)
        if fitted:
            self._plane = plane
        # NaN/inf points (rare) are zeroed so that no arithmetic below meets them.
        xyz_clean = xyz if ri.n_bad == 0 else \
            np.where(ri.finite[:, None], xyz, 0.0).astype(np.float32, copy=False)
        h = plane.height(xyz_clean).astype(np.float32, copy=False)
        x, y = xyz_clean[:, 0], xyz_clean[:, 1]
        cell = self.grid.cells(ri.range_xy_m, ri.azimuth_rad)
        if not valid.any():
            return self._empty(plane, fitted, n_in, valid, np.zeros(n_pts, dtype=bool), h, cell)
        vertical, foot = self._steep(ri, h)
        vertical &= valid
        cand = valid & ~vertical
        vi = cand.nonzero()[0]
        if vi.size == 0:
            return self._empty(plane, fitted, n_in, valid, vertical, h, cell)
        # The cells up to one ring beyond the farthest point (an indoor revolution reaches 15
        # m of the grid's 300): the rings beyond have no points, no ground and take the fill
        # of that empty ring (see _fill), so the cell-level work stops there.
        full = self.grid
        all_valid = vi.size + int(np.count_nonzero(vertical)) == n_pts
        cell_valid = cell if all_valid else cell[valid.nonzero()[0]]
        last = int(cell_valid.max() // full.sectors)
        grid = self._grid_to(min(last + 2, full.rings))
        nc = grid.n_cells
        c = cell[vi]
        xv, yv, hv = x[vi], y[vi], h[vi]
        zmin = np.full(nc, np.inf, dtype=np.float32)
        np.minimum.at(zmin, c, hv)
        seed = (hv < zmin[c] + np.float32(cfg.seed_band_m)).nonzero()[0]
        cnt, mx, my, mz, a, b, rms = _cell_planes(c[seed], xv[seed], yv[seed], hv[seed], nc,
                                                  cfg.slope_regularisation)
        mx, my, mz, a, b = (v.astype(np.float32) for v in (mx, my, mz, a, b))
        flat = (cnt >= 3) & (a * a + b * b <= np.float32(self._tan_slope ** 2)) \
            & (rms <= cfg.max_cell_rms_m)
        # A cell that is mostly object surface (a crouching person filling a cell in the
        # lowest laser's blind zone) is not ground: its few flat points are a back or a top.
        # (A valid point is vertical or a candidate: the vertical ones counted as the rest.)
        n_all = np.bincount(cell_valid, minlength=nc)
        n_cand = np.bincount(c, minlength=nc)
        n_vert = n_all - n_cand
        flat &= n_vert <= _MAX_VERTICAL_FRACTION * n_all
        # A cell whose points are mostly wall feet (the lowest return of a hoarding or a cabin
        # seen across the ground before it, up to a ring spacing above that ground) is a line
        # on a wall, not a patch of ground: its points are ground only on the plane of an
        # adjacent ground cell.
        foot_v = foot[vi]  # the candidates' feet
        n_foot = np.bincount(c[foot_v.nonzero()[0]], minlength=nc)
        foot_cell = flat & (n_foot > _FOOT_FRACTION * n_cand)
        flat &= ~foot_cell
        seed_cell = flat & (mz <= cfg.seed_height_m)
        # Join flat neighbours whose heights differ by a walkable slope or step.
        # The height change is judged against the cells' own planes (mean gradient times the
        # offset): a slope the cells measure is followed, but a single-ring cell (no radial
        # gradient) on a person's or a truck's side, level with nothing, is not joined to the
        # ground half a metre below it just because their centroids are a metre apart.
        pa, pb = grid.pairs
        # Only pairs of flat cells can join.
        both = (flat[pa] & flat[pb]).nonzero()[0]
        pa, pb = pa[both], pb[both]
        ddx, ddy = mx[pb] - mx[pa], my[pb] - my[pa]
        dist = np.sqrt(ddx * ddx + ddy * ddy)
        # Both cells must measure a slope for it to be followed (the smaller of the two
        # predictions, nothing when they disagree): a crouching person's back is a tilted,
        # smooth patch, but the ground beside it is level.
        pa_, pb_ = a[pa] * ddx + b[pa] * ddy, a[pb] * ddx + b[pb] * ddy
        pred = np.where(pa_ * pb_ > 0, np.sign(pa_) * np.minimum(np.abs(pa_), np.abs(pb_)), 0.0)
        join = np.abs(mz[pb] - mz[pa] - pred) <= cfg.step_m + self._tan_join * dist
        _, comp = components(nc, pa[join], pb[join])
        comp_seeded = np.bincount(comp, seed_cell, comp.max() + 1) > 0
        ground_cell = flat & comp_seeded[comp]
        c0 = mz - a * mx - b * my
        if foot_cell.any():
            self._level_feet(grid, ground_cell, foot_cell, mx, my, mz, c0, a, b)
        # Points: own cell plane, then the adjacent ground cells' planes (edge cells).
        g_own = _eval(c, xv, yv, c0, a, b)
        dh = hv - g_own
        gc = ground_cell[c]
        # A wall's foot is up to a ring spacing above the ground before it; a foot is ground
        # only close to a ground plane.
        thr = np.where(foot_v, np.float32(_FOOT_LEVEL_M), np.float32(cfg.ground_threshold_m))
        is_g = gc & (dh <= thr) & (dh >= -cfg.below_ground_m)
        # Only points near their own cell's plane can lie on a neighbour's (a wall a metre up
        # cannot), and only in cells with a ground cell beside them: the four neighbour planes
        # at once, as (4, n) arrays.
        nbt = grid.neighbour_table
        beside = ground_cell[nbt].any(axis=0)
        rest = (~is_g & (dh <= _NEIGHBOUR_BAND_M) & beside[c]).nonzero()[0]
        if rest.size:
            nb = nbt[:, c[rest]]
            dn = hv[rest] - (c0[nb] + a[nb] * xv[rest] + b[nb] * yv[rest])
            is_g[rest] |= (ground_cell[nb] & (np.abs(dn) <= thr[rest])).any(axis=0)
        # float32 throughout: a float64 table would turn every per-point array below into
        # float64 (twice the memory traffic).
        cell_ground = np.empty(full.n_cells, dtype=np.float32)
        cell_ground[:nc] = self._fill(grid, np.where(ground_cell, mz, np.float32(np.nan)))
        if nc < full.n_cells:
            s = full.sectors
            cell_ground[nc:].reshape(-1, s)[:] = cell_ground[nc - s:nc]
        g_local = np.where(gc, g_own, cell_ground[c])
        above = hv - g_local
        is_ground = np.zeros(n_pts, dtype=bool)
        is_ground[vi] = is_g
        noise = np.zeros(n_pts, dtype=bool)
        noise[vi] = ~is_g & (above < -cfg.below_ground_m)
        # Points on object surfaces: height above the filled local ground of their cell
        # (computed for all points at once, then the others overwritten: fewer gathers).
        above_all = h - cell_ground[cell]
        above_all[vi] = above
        if not all_valid:
            above_all[(~valid).nonzero()[0]] = 0.0
        return GroundResult(plane=plane, plane_fitted=fitted, plane_inliers=n_in,
                            is_ground=is_ground, noise=noise, vertical=vertical, height_m=h,
                            above_ground_m=above_all, cell=cell,
                            cell_ground_m=cell_ground,
                            n_ground_cells=int(ground_cell.sum()))

    def _level_feet(self, grid: PolarGrid, ground_cell: np.ndarray, foot_cell: np.ndarray,
                    mx: np.ndarray, my: np.ndarray, mz: np.ndarray, c0: np.ndarray,
                    a: np.ndarray, b: np.ndarray) -> None:
        """
        Wall-foot cells that lie on the ground before them are ground after all (in place).

        The ground running up to a wall is a foot too (the ring above it hits the wall); it is
        level with the plane of the nearest ground cell inward along its sector, extended to
        it, where a wall's lowest return is up to a ring spacing above that plane.
        """
        fc = foot_cell.nonzero()[0]
        rows = np.arange(grid.rings)[:, None]
        inward = np.maximum.accumulate(
            np.where(ground_cell.reshape(grid.rings, grid.sectors), rows, -1), axis=0)
        src_ring = inward.reshape(-1)[fc]
        src = np.maximum(src_ring, 0) * grid.sectors + fc % grid.sectors
        pred = c0[src] + a[src] * mx[fc] + b[src] * my[fc]
        level = (src_ring >= 0) & (np.abs(mz[fc] - pred) <= _FOOT_LEVEL_M)
        ground_cell[fc[level]] = True

    def _fill(self, grid: PolarGrid, cell_h: np.ndarray) -> np.ndarray:
        """
        Ground under cells without ground (float64 (R*S,) from float32 ``cell_h``, NaN: none).

        The mean of the ground cells beside them (same ring, either side, then one ring
        in/out), else the nearest along the sector, else 0.
        """
        rings, s = grid.rings, grid.sectors
        have = ~np.isnan(cell_h)
        # The six neighbours as shifted views of an image padded by one ring (no ground)
        # either end and two sectors wrapped round either side: additions of whole images,
        # in the neighbour order (0, +1), (0, -1), (+1, 0), (-1, 0), (0, +2), (0, -2).
        z = np.zeros((rings + 2, s + 4))
        n = np.zeros((rings + 2, s + 4), dtype=np.int8)
        for pad, v in ((z, np.where(have, cell_h, 0.0)), (n, have)):
            v = v.reshape(rings, s)
            pad[1:-1, 2:-2] = v
            pad[1:-1, :2] = v[:, -2:]
            pad[1:-1, -2:] = v[:, :2]
        views = [(slice(1 - dr, 1 - dr + rings), slice(2 - ds, 2 - ds + s))
                 for dr, ds in ((0, 1), (0, -1), (1, 0), (-1, 0), (0, 2), (0, -2))]
        acc = z[views[0]] + z[views[1]]
        num = n[views[0]] + n[views[1]]
        for v in views[2:]:
            acc += z[v]
            num += n[v]
        num = num.reshape(-1)
        img = np.where(have, cell_h,
                       np.where(num > 0, acc.reshape(-1) / np.maximum(num, 1).astype(np.float64),
                                np.nan))
        # Nearest along the sector, in sector-major order (each sector's rings contiguous):
        # one running max (min) over the whole array finds the last (next) cell with ground,
        # as a sector's own floor (ceiling) index bounds everything before (after) it.
        img_t = img.reshape(rings, s).T.reshape(-1)
        have_t = ~np.isnan(img_t)
        pos, first = grid.sector_major_pos, grid.sector_major_first
        idx_in = np.maximum.accumulate(np.where(have_t, pos, first - 1))
        idx_out = np.minimum.accumulate(np.where(have_t, pos, first + rings)[::-1])[::-1]
        inward = idx_in >= first
        outward = idx_out < first + rings
        out = np.where(inward, img_t[np.maximum(idx_in, 0)],
                       np.where(outward, img_t[np.minimum(idx_out, pos.size - 1)], 0.0))
        return out.reshape(s, rings).T.reshape(-1)

    def _empty(self, plane: Plane, fitted: bool, n_in: int, valid: np.ndarray,
               vertical: np.ndarray, h: np.ndarray, cell: np.ndarray) -> GroundResult:
        n = valid.shape[0]
        return GroundResult(plane=plane, plane_fitted=fitted, plane_inliers=n_in,
                            is_ground=np.zeros(n, dtype=bool), noise=np.zeros(n, dtype=bool),
                            vertical=vertical, height_m=h,
                            above_ground_m=np.where(valid, h, 0.0).astype(np.float32),
                            cell=cell, cell_ground_m=np.zeros(self.grid.n_cells, np.float32),
                            n_ground_cells=0)
