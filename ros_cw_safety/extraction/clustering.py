"""
Clustering of the above-ground points: voxel segmentation by region growing (26-neighbour).

Region growing over occupied voxels is the connected components of the voxel adjacency
graph; it is computed at once (sorted voxel keys, one ``searchsorted`` per half-neighbourhood
offset, :func:`components`) instead of a queue per seed. A
range-image pass adds the links voxels cannot see: the VLP-16's rings are 2 degrees apart, so
at 20 m the same person's points on adjacent rings are 0.7 m apart vertically; vertically
adjacent pixels of one column are linked when closer than ``vertical_gap_factor`` times the
ring spacing at their range.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from ros_cw_safety.extraction.config import ClusteringConfig
from ros_cw_safety.extraction.range_image import RangeImage

_RING_SPACING_RAD = np.radians(2.0)
_FRONT_MIN_LENGTH_M = 1.5
_BITS = 21
_BIAS = 1 << (_BITS - 1)
# The four neighbour columns (dx, dy) of the half-neighbourhood, searched at dz = -1.
_COLUMN_STEPS = ((0, 1), (1, -1), (1, 0), (1, 1))
# Fewer points than this sort by merge sort (two radix passes cost more than it there).
_RADIX_MIN_POINTS = 2048


def components(n: int, a: np.ndarray, b: np.ndarray) -> tuple[int, np.ndarray]:
    """
    Connected components of the undirected graph of ``n`` nodes and edges (a, b).

    Returns (K, label (n,) int64 in 0..K-1, numbered by each component's lowest node, as
    scipy.sparse.csgraph.connected_components does). Vectorised union-find: every round
    hooks each root onto the smallest root it shares an edge with, then compresses the
    paths fully, so the number of components joined by edges at least halves per round
    (two rounds on a revolution's voxels); twice as fast as building a sparse matrix.
    """
    a, b = np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64)
    lab = np.arange(n, dtype=np.int64)
    if a.size:
        # The first round without gathers: every node is its own root.
        np.minimum.at(lab, np.maximum(a, b), np.minimum(a, b))
        lab = _hook(_compress(lab), a, b)
    return _number(lab)


def _hook(lab: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The union-find rounds of :func:`components` from pointers ``lab`` (lab[x] <= x)."""
    while a.size:
        la, lb = lab[a], lab[b]
        differ = (la != lb).nonzero()[0]
        if differ.size == 0:
            break
        # Index arrays, not boolean masks: masked selection is several times slower here.
        a, b, la, lb = a[differ], b[differ], la[differ], lb[differ]
        # lab[x] <= x always holds, so the pointers never cycle.
        np.minimum.at(lab, np.maximum(la, lb), np.minimum(la, lb))
        lab = _compress(lab)
    return lab


def _compress(lab: np.ndarray) -> np.ndarray:
    """Every pointer onto its root."""
    while True:
        # Four jumps per test: chains along a wall run hundreds deep.
        nxt = lab[lab]
        lab = nxt[nxt]
        if (lab == nxt).all():
            return lab
        lab = lab[lab]


def _number(lab: np.ndarray) -> tuple[int, np.ndarray]:
    """(K, component of each node) from root pointers, numbered by the roots (lowest nodes)."""
    root = lab == np.arange(lab.shape[0])
    ids = root.cumsum() - 1
    return int(np.count_nonzero(root)), ids[lab]


@dataclass
class Clusters:
    """
    Connected components of the selected points.

    ``point_index`` (M,) int64 indices of the clustered points in the revolution, ``label``
    (M,) int64 component of each (0..K-1), ``voxel_label`` (V,) int64 and ``point_voxel``
    (M,) int64 (each point's voxel), ``n_clusters`` K.
    """

    point_index: np.ndarray
    label: np.ndarray
    point_voxel: np.ndarray
    voxel_label: np.ndarray
    voxel_keys: np.ndarray
    n_clusters: int
    first_piece: int | None = None  # clusters from here on were cut out by split_people


def voxel_keys(xyz: np.ndarray, voxel_size_m: float) -> np.ndarray:
    """Packed int64 voxel keys (21 bits per axis, +-1M voxels) of points (N, 3)."""
    v = np.floor(xyz / voxel_size_m).astype(np.int64) + _BIAS
    return (v[:, 0] << (2 * _BITS)) | (v[:, 1] << _BITS) | v[:, 2]


def _grid(cols: np.ndarray, voxel_size_m: float) -> tuple[np.ndarray, np.ndarray | None,
                                                          int, int]:
    """
    Voxel keys of points ``cols`` (3, n) packed into as few bits as their extent needs.

    Returns (keys (n,), origin (3,) int64 or None, shift of y, shift of z). The voxels are
    those of :func:`voxel_keys` (the same float64 division and floor) and the keys sort in
    the same order (x, then y, then z), but int32 keys sort and compare faster than int64.
    Each axis keeps a free voxel below and above the extent, so a neighbour offset never
    carries into the next axis. Far off or wider than 31 bits: origin None and the packed
    keys of :func:`voxel_keys` themselves.
    """
    v = cols.astype(np.float64)
    np.divide(v, voxel_size_m, out=v)
    np.floor(v, out=v)
    lo = v.min(axis=1)
    hi = v.max(axis=1)
    bits = [int(s).bit_length() for s in hi - lo + 2]
    if sum(bits) <= 31 and lo.min() + _BIAS >= 0 and hi.max() + _BIAS < 1 << _BITS:
        org = lo - 1
        v -= org[:, None]
        vi = v.astype(np.int32)
        sz, sy = bits[2], bits[1] + bits[2]
        vi[0] <<= sy
        vi[1] <<= sz
        vi[0] |= vi[1]
        vi[0] |= vi[2]
        return vi[0], org.astype(np.int64), sy, sz
    vi = v.astype(np.int64) + _BIAS
    return (vi[0] << (2 * _BITS)) | (vi[1] << _BITS) | vi[2], None, 2 * _BITS, _BITS


def _stable_order(keys: np.ndarray) -> np.ndarray:
    """
    ``np.argsort(keys, kind='stable')`` of voxel keys.

    Non-negative int32 keys of a few thousand points or more sort as two stable radix passes
    of 16 bits (numpy sorts 16-bit integers by radix, O(n); low half first, then the high
    half of the keys in that order): 0.8 of one merge sort on a single-return revolution's
    keys, 0.45 on a dual-return one's.
    """
    if keys.dtype != np.int32 or keys.shape[0] < _RADIX_MIN_POINTS:
        return keys.argsort(kind='stable')
    u = keys.view(np.uint32)
    low = u.astype(np.uint16).argsort(kind='stable')  # the cast keeps the low 16 bits
    high = (u[low] >> 16).astype(np.uint16)
    return low[high.argsort(kind='stable')]


def _padded_index(ri: RangeImage) -> np.ndarray:
    """The range image's flat (17 * W,) index with a row of -1 above the top ring."""
    if ri.index_padded is None:
        ri.index_padded = np.concatenate([ri.index, np.full((1, ri.width), -1, np.int64)])
    return ri.index_padded.reshape(-1)


def _sorted_positions(needles: np.ndarray, keys: np.ndarray, ar: np.ndarray) -> np.ndarray:
    """
    ``np.searchsorted(keys, needles)`` for sorted needles, by a merge (twice as fast).

    A stable sort of the two sorted runs is one merge; needles placed first come before equal
    keys, and their merged positions in order, less their own ranks, count the keys before.
    """
    order = np.concatenate([needles, keys]).argsort(kind='stable')
    return (order < needles.shape[0]).nonzero()[0] - ar


def cluster(xyz: np.ndarray, select: np.ndarray, ri: RangeImage,
            cfg: ClusteringConfig) -> Clusters:
    """Region-grow the points ``select`` (N,) bool of a revolution (xyz (N, 3), sensor frame)."""
    idx = select.nonzero()[0]
    if idx.size == 0:
        z = np.zeros(0, dtype=np.int64)
        return Clusters(idx, z, z, z, np.zeros(0, np.int64), 0)
    # Contiguous coordinate columns: per-point arithmetic on the strided columns of an (n, 3)
    # array is several times slower. (From an (N, 3) view of contiguous columns, xyz = c.T,
    # gathered along them directly.)
    if xyz.T.flags.c_contiguous:
        cols = xyz.T.take(idx, axis=1)
    else:
        cols = np.ascontiguousarray(xyz.take(idx, axis=0).T)
    keys, org, sy, sz = _grid(cols, cfg.voxel_size_m)
    # The occupied voxels and each point's, by one sort (as np.unique does, less its
    # overhead).
    order = _stable_order(keys)
    sk = keys[order]
    first = np.empty(sk.shape[0], dtype=bool)
    first[0] = True
    np.not_equal(sk[1:], sk[:-1], out=first[1:])
    uk = sk[first]
    inverse = np.empty(sk.shape[0], dtype=np.int64)
    inverse[order] = first.cumsum() - 1
    nv = uk.shape[0]
    # Edges (lo, hi) with lo < hi (or one voxel twice): the first union-find round needs no
    # gathers.
    lo_list, hi_list = [], []
    # The 13 half-neighbourhood offsets: (0, 0, +1) is the next key when present; the other
    # twelve are 4 columns x dz in (-1, 0, +1), and keys of one column are consecutive in the
    # sorted order, so one position per column finds all three.
    if nv > 1:
        up = (uk[1:] == uk[:-1] + 1).nonzero()[0]
        lo_list.append(up)
        hi_list.append(up + 1)
    pad = np.concatenate([uk, np.full(3, np.iinfo(uk.dtype).max, dtype=uk.dtype)])
    ar = np.arange(nv)
    unsigned = np.uint32 if uk.dtype == np.int32 else np.uint64
    for dx, dy in _COLUMN_STEPS:
        base = uk + ((dx << sy) + (dy << sz) - 1)
        pos = _sorted_positions(base, uk, ar)
        for j in range(3):
            p = pos + j if j else pos
            # 0 <= key - base <= 2, as one unsigned comparison.
            hit = ((pad[p] - base).view(unsigned) <= 2).nonzero()[0]
            if hit.size:
                lo_list.append(hit)
                hi_list.append(p[hit])
    if cfg.vertical_gap_factor > 0.0:
        # Range-image pass: the pixel one ring up in the same column.
        local = np.full(select.shape[0] + 1, -1, dtype=np.int64)
        local[idx] = np.arange(idx.size)
        # The pixel one ring up, for the selected points only (-1, no return: local[-1]).
        up = _padded_index(ri)[ri.pixel[idx] + ri.width]
        up_local = local[up]
        a = (up_local >= 0).nonzero()[0]
        if a.size:
            b = up_local[a]
            xa, ya, za = cols[0][a], cols[1][a], cols[2][a]
            dxa, dya, dza = xa - cols[0][b], ya - cols[1][b], za - cols[2][b]
            gap2 = dxa * dxa + dya * dya + dza * dza
            rng = np.sqrt(xa * xa + ya * ya + za * za)
            lim = cfg.vertical_gap_factor * _RING_SPACING_RAD * rng + cfg.voxel_size_m
            link = (gap2 <= lim * lim).nonzero()[0]
            va, vb = inverse[a[link]], inverse[b[link]]
            lo_list.append(np.minimum(va, vb))
            hi_list.append(np.maximum(va, vb))
    lab = np.arange(nv, dtype=np.int64)
    if lo_list:
        lo_e, hi_e = np.concatenate(lo_list), np.concatenate(hi_list)
        # The first round of components(): every voxel is its own root.
        np.minimum.at(lab, hi_e, lo_e)
        lab = _hook(_compress(lab), lo_e, hi_e)
    n, vlabel = _number(lab)
    if org is None:
        ukeys = uk
    else:
        # Back to the packed keys of voxel_keys (a few thousand voxels, not every point).
        ukeys = ((((uk >> sy) + (org[0] + _BIAS)) << (2 * _BITS))
                 | ((((uk >> sz) & ((1 << (sy - sz)) - 1)) + (org[1] + _BIAS)) << _BITS)
                 | ((uk & ((1 << sz) - 1)) + (org[2] + _BIAS)))
    label = vlabel[inverse]
    if cfg.merge_gap_m >= 0.0 and n > 1:
        n, merged = _merge_columns(cols, label, vlabel, n, cfg)
        if merged is not vlabel:
            vlabel = merged
            label = vlabel[inverse]
    return Clusters(point_index=idx, label=label, point_voxel=inverse,
                    voxel_label=vlabel, voxel_keys=ukeys, n_clusters=int(n))


def _merge_columns(cols: np.ndarray, label: np.ndarray, vlabel: np.ndarray, n: int,
                   cfg: ClusteringConfig) -> tuple[int, np.ndarray]:
    """
    Merge clusters stacked over one footprint (a person whose middle rings were occluded).

    Two clusters merge when their horizontal boxes overlap within ``merge_gap_m`` and the
    vertical gap between them is at most ``merge_vertical_gap_m``. Returns ``vlabel``
    itself when nothing merges.
    """
    # Any order within a cluster will do; labels that fit 16 bits sort by radix (O(n)).
    order = (label.astype(np.uint16) if n <= 1 << 16 else label).argsort(kind='stable')
    cnt = np.bincount(label, minlength=n)
    starts = np.concatenate([[0], cnt.cumsum()[:-1]])
    # Boxes (K, 3) from the sorted coordinate columns (contiguous rows reduce faster).
    ps = cols.take(order, axis=1)
    lo = np.minimum.reduceat(ps, starts, axis=1).T
    hi = np.maximum.reduceat(ps, starts, axis=1).T
    g = cfg.merge_gap_m
    small = (hi[:, 0] - lo[:, 0] <= cfg.merge_max_footprint_m) & \
        (hi[:, 1] - lo[:, 1] <= cfg.merge_max_footprint_m)
    cand = small.nonzero()[0]
    if cand.size < 2:
        return n, vlabel
    # Only pairs whose x-intervals overlap within g (not all pairs): sorted by x-lo, the
    # partners of a box are the boxes after it that start by its x-hi + g (g >= 0, so the
    # other half of the x-test holds for them).
    cand = cand[lo[cand, 0].argsort(kind='stable')]
    end = np.searchsorted(lo[cand, 0], hi[cand, 0] + g, side='right')
    span = end - np.arange(1, cand.size + 1)
    tot = int(span.sum())
    if tot == 0:
        return n, vlabel
    first = np.repeat(np.arange(cand.size), span)
    second = np.arange(tot) - np.repeat(np.cumsum(span) - span - np.arange(1, cand.size + 1),
                                        span)
    ia, ib = cand[first], cand[second]
    overlap = ((lo[ia, 0] <= hi[ib, 0] + g) & (lo[ib, 0] <= hi[ia, 0] + g)
               & (lo[ia, 1] <= hi[ib, 1] + g) & (lo[ib, 1] <= hi[ia, 1] + g))
    vgap = np.maximum(lo[ia, 2] - hi[ib, 2], lo[ib, 2] - hi[ia, 2])
    join = overlap & (vgap <= cfg.merge_vertical_gap_m)
    if not join.any():
        return n, vlabel
    n2, comp = components(n, ia[join], ib[join])
    return int(n2), comp[vlabel]


def front_split(xyz: np.ndarray, select: np.ndarray, ri: RangeImage, cfg: ClusteringConfig,
                arm_azimuth_rad: float, offset_m: float, half_width_m: float,
                reach_min_m: float, reach_max_m: float, bucket_size_m: float,
                static: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """
    The machine's front (boom, arm, bucket) seen by a scanner on the upper structure.

    The front moves in a vertical plane fixed in the sensor frame (the scanner turns with the
    cab): the corridor of ``half_width_m`` round it is region-grown alone, and the component
    reaching in to the machine (its boom foot, nearer than ``reach_min_m``) is the front; its
    points within ``bucket_size_m`` of its far end are the bucket. Otherwise the bucket, the
    arm and the boom are one cluster with the machine (and with the truck it dumps into).
    ``static`` (N,) points in static voxels (left out of the corridor). Returns (front points
    (N,) bool, bucket points (N,) bool); both empty when no front.
    """
    n = select.shape[0]
    none = np.zeros(n, dtype=bool)
    c, s = np.cos(arm_azimuth_rad), np.sin(arm_azimuth_rad)
    along = xyz[:, 0] * c + xyz[:, 1] * s
    side = -xyz[:, 0] * s + xyz[:, 1] * c - offset_m
    corridor = select & (np.abs(side) <= half_width_m) & (along >= -0.5) & (along <= reach_max_m)
    if static is not None:
        corridor &= ~static  # the truck it dumps into, a spoil heap: not the front
    if np.count_nonzero(corridor) < 3:
        return none, none
    cl = cluster(xyz, corridor, ri, dataclasses.replace(cfg, merge_gap_m=-1.0))
    a = along[cl.point_index]
    near = np.full(cl.n_clusters, np.inf)
    far = np.full(cl.n_clusters, -np.inf)
    np.minimum.at(near, cl.label, a)
    np.maximum.at(far, cl.label, a)
    # The lowest lasers pass over the boom foot: the front starts within 1 m beyond the
    # bucket's closest reach, and it is long (boom and arm; a person is not). Of those, the
    # one reaching farthest (the cab roof and deck under the scanner are nearer, and short).
    ok = (near <= reach_min_m + 1.0) & (far - near >= _FRONT_MIN_LENGTH_M)
    if not ok.any():
        return none, none
    k = int(np.argmax(np.where(ok, far, -np.inf)))
    front_idx = cl.point_index[cl.label == k]
    tip = xyz[front_idx[int(np.argmax(along[front_idx]))]]
    d = np.linalg.norm(xyz[front_idx] - tip, axis=1)
    # The bucket hangs at the far end; from above, a level scanner sees its top on the lowest
    # lasers only (not its width), so its length from the tip bounds it.
    end = bucket_size_m
    front = none.copy()
    front[front_idx] = True
    bucket = none.copy()
    bucket[front_idx[d <= end]] = True
    return front, bucket


def append_front(cl: Clusters, xyz: np.ndarray, front: np.ndarray, bucket: np.ndarray,
                 voxel_size_m: float) -> tuple[Clusters, int]:
    """``cl`` plus two clusters: the bucket and the rest of the front (returns the bucket's)."""
    idx = front.nonzero()[0]
    lab = np.where(bucket[idx], 0, 1).astype(np.int64)
    keys = voxel_keys(xyz[idx].astype(np.float64), voxel_size_m) * 2 + lab
    ukeys, inverse = np.unique(keys, return_inverse=True)
    k0, v0 = cl.n_clusters, cl.voxel_label.shape[0]
    out = Clusters(point_index=np.concatenate([cl.point_index, idx]),
                   label=np.concatenate([cl.label, (lab + k0).astype(np.int64)]),
                   point_voxel=np.concatenate([cl.point_voxel,
                                               inverse.reshape(-1).astype(np.int64) + v0]),
                   voxel_label=np.concatenate([cl.voxel_label,
                                               (ukeys % 2 + k0).astype(np.int64)]),
                   voxel_keys=np.concatenate([cl.voxel_keys, ukeys // 2]),
                   n_clusters=k0 + 2)
    return out, k0


def split_people(xyz: np.ndarray, cl: Clusters, ri: RangeImage, above_ground: np.ndarray,
                 voxel_size_m: float, static: Callable[[np.ndarray], np.ndarray],
                 person_side_m: float = 1.0, jump_m: float = 0.25, near_m: float = 25.0,
                 static_share: float = 0.5, piece_static_share: float = 0.2) -> Clusters:
    """
    Cut a person standing against a parked truck, a cabin or a stack out of its cluster.

    Voxels link a person to a wall up to about 0.7 m away (the range-image pass farther).
    Within each cluster wider than ``person_side_m`` that comes within ``near_m`` of the
    sensor and is mostly (``static_share`` of its points) background (``static(idx)``: per
    revolution point index, in a static voxel), the range image is re-segmented: pixels
    adjacent along a ring (one or two columns) or on the next ring up stay linked when their
    horizontal ranges differ by at most ``jump_m``. A resulting piece that could be a person
    (no wider than ``person_side_m``, standing within 1.2 m of the ground, its top 0.35-2.4 m
    up, 5 points or more) and is not background itself (at most ``piece_static_share``)
    becomes a cluster of its own; the rest stays one cluster, as it was. Only the background
    tells a person from a piece of what he stands by: the moving machine's bucket cut off its
    arm, or a piece of the truck seen past the arm, look the same.
    """
    k = cl.n_clusters
    if k == 0:
        return cl
    pi = cl.point_index
    lab = cl.label
    # Per-cluster horizontal extent and nearest range from the voxels (fewer than points),
    # by one sort of their labels.
    vk = cl.voxel_keys
    vl = cl.voxel_label
    vo = (vl.astype(np.uint16) if k <= 1 << 16 else vl).argsort(kind='stable')
    vx = ((vk[vo] >> (2 * _BITS)) & ((1 << _BITS) - 1)) - _BIAS
    vy = ((vk[vo] >> _BITS) & ((1 << _BITS) - 1)) - _BIAS
    st = np.concatenate([[0], np.bincount(vl, minlength=k).cumsum()[:-1]])
    lo_x, hi_x = np.minimum.reduceat(vx, st), np.maximum.reduceat(vx, st)
    lo_y, hi_y = np.minimum.reduceat(vy, st), np.maximum.reduceat(vy, st)
    vr2 = (vx * vx + vy * vy).astype(np.float64)
    near = np.sqrt(np.minimum.reduceat(vr2, st)) * voxel_size_m
    # Wider than a person (in whole voxels), and near enough to matter.
    big = ((np.maximum(hi_x - lo_x, hi_y - lo_y) + 1) * voxel_size_m > person_side_m + 0.5) \
        & (near <= near_m)
    sel = big[lab].nonzero()[0]
    if sel.size == 0:
        return cl
    is_static = static(pi[sel])
    total = np.bincount(lab, minlength=k)
    share = np.bincount(lab[sel], weights=is_static, minlength=k) / np.maximum(total, 1)
    keep = share[lab[sel]] >= static_share
    sel, is_static = sel[keep], is_static[keep]
    if sel.size == 0:
        return cl
    g = pi[sel]  # revolution indices of the points of the big clusters
    n = xyz.shape[0]
    local = np.full(n + 1, -1, dtype=np.int64)
    local[g] = np.arange(g.size)
    owner = lab[sel]
    w = ri.width
    flat = _padded_index(ri)  # one ring up from the top ring: -1
    pix = ri.pixel[g]
    col = ri.col[g]
    rg = ri.range_xy_m[g]
    a_list, b_list = [], []
    # The pixels one and two columns on along the ring (wrapping round the revolution: less
    # one row's width past the last column) and one ring up.
    for nbp in (pix + 1 - w * (col >= w - 1), pix + 2 - w * (col >= w - 2), pix + w):
        j = local[flat[nbp]]  # -1 where no point or not in a big cluster (local[-1] = -1)
        m = (j >= 0).nonzero()[0]
        m = m[owner[j[m]] == owner[m]]
        a_list.append(m)
        b_list.append(j[m])
    a, b = np.concatenate(a_list), np.concatenate(b_list)
    step = np.abs(rg[a] - rg[b]) > jump_m
    nseg, seg = components(g.size, a[~step], b[~step])
    # Per piece: extent, points, height above ground.
    cnt = np.bincount(seg, minlength=nseg)
    # The points by piece (one radix sort of the piece ids; every piece has a point), each
    # piece's extremes by one reduction along contiguous rows (a minimum is the same in any
    # order; only comparisons and differences of them follow, so the sign of a zero cannot
    # matter), widened to float64 after.
    by_piece = (seg.astype(np.uint16) if nseg <= 1 << 16 else seg).argsort(kind='stable')
    starts = np.concatenate([[0], cnt.cumsum()[:-1]])
    vals = np.stack([xyz[:, 0].take(g), xyz[:, 1].take(g), above_ground[g]])
    vals = vals.take(by_piece, axis=1)
    mins = np.minimum.reduceat(vals, starts, axis=1).T.astype(np.float64)
    maxs = np.maximum.reduceat(vals, starts, axis=1).T.astype(np.float64)
    side = np.maximum(maxs[:, 0] - mins[:, 0], maxs[:, 1] - mins[:, 1])
    piece_static = np.bincount(seg, weights=is_static, minlength=nseg) / np.maximum(cnt, 1)
    person = ((cnt >= 5) & (side <= person_side_m) & (mins[:, 2] <= 1.2)
              & (maxs[:, 2] >= 0.35) & (maxs[:, 2] <= 2.4)
              & (piece_static <= piece_static_share))
    # Along its edge within the cluster the piece stands in front of background (a person
    # before a wall); the bucket cut off the arm it hangs from is not.
    a, b = a[step], b[step]
    a, b = np.concatenate([a, b]), np.concatenate([b, a])
    edge = seg[a] != seg[b]
    a, b = a[edge], b[edge]
    n_edge = np.bincount(seg[a], minlength=nseg)
    edge_static = np.bincount(seg[a], weights=is_static[b], minlength=nseg)
    behind = np.bincount(seg[a], weights=(rg[b] > rg[a]), minlength=nseg)
    person &= (n_edge >= 2) & (edge_static >= 0.8 * n_edge) & (behind >= 0.8 * n_edge)
    # Never the whole cluster: a piece must leave something of it behind.
    seg_owner = np.zeros(nseg, dtype=np.int64)
    seg_owner[seg] = owner
    per_owner = np.bincount(seg_owner[person], weights=cnt[person], minlength=k)
    person &= per_owner[seg_owner] < total[seg_owner]
    cut = person.nonzero()[0]
    if cut.size == 0:
        return cl
    new_id = np.full(nseg, -1, dtype=np.int64)
    new_id[cut] = k + np.arange(cut.size)
    label = lab.copy()
    moved = new_id[seg] >= 0
    label[sel[moved]] = new_id[seg[moved]]
    # Voxels: a voxel takes the label of its first point (pieces and rests rarely share one).
    vlabel = cl.voxel_label.copy()
    vlabel[cl.point_voxel] = label
    return Clusters(point_index=pi, label=label, point_voxel=cl.point_voxel,
                    voxel_label=vlabel, voxel_keys=cl.voxel_keys,
                    n_clusters=k + int(cut.size), first_piece=k)
