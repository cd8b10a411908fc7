"""
cluster() against a plain statement of what it computes (no sorting tricks, no packed bits).

The reference takes the voxels by np.unique of voxel_keys, their 26-neighbours by a k-d tree
in voxel coordinates (Chebyshev distance 1), the range-image links pair by pair as the
module's docstring states them, scipy's connected components, and the stacked-cluster merge
over all pairs of small clusters. cluster() must give the very same arrays.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from extraction_scenes import Box, Scene, revolution, worker
from ros_cw_safety.extraction.clustering import (
    _BIAS,
    _BITS,
    _RING_SPACING_RAD,
    cluster,
    voxel_keys,
)
from ros_cw_safety.extraction.config import ClusteringConfig
from ros_cw_safety.extraction.range_image import project
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree


def _components(n: int, a: np.ndarray, b: np.ndarray) -> tuple[int, np.ndarray]:
    graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(n, n))
    k, lab = connected_components(graph, directed=False)
    return int(k), lab.astype(np.int64)


def _reference(xyz, select, ri, cfg):
    idx = np.flatnonzero(select)
    pts = xyz[idx]
    keys = voxel_keys(pts.astype(np.float64), cfg.voxel_size_m)
    ukeys, inverse = np.unique(keys, return_inverse=True)
    mask = (1 << _BITS) - 1
    vox = np.stack([(ukeys >> (2 * _BITS)) & mask, (ukeys >> _BITS) & mask, ukeys & mask],
                   axis=1) - _BIAS
    pairs = cKDTree(vox.astype(np.float64)).query_pairs(1.0, p=np.inf, output_type='ndarray')
    a, b = [pairs[:, 0]], [pairs[:, 1]]
    if cfg.vertical_gap_factor > 0.0:
        row, col = ri.pixel[idx] // ri.width, ri.pixel[idx] % ri.width
        local = {int(p): k for k, p in enumerate(idx)}
        for k in range(idx.size):
            if row[k] + 1 >= ri.index.shape[0]:
                continue
            j = local.get(int(ri.index[row[k] + 1, col[k]]))
            if j is None:
                continue
            p, q = pts[k], pts[j]
            d = p - q
            gap2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
            rng = np.sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2])
            lim = cfg.vertical_gap_factor * _RING_SPACING_RAD * rng + cfg.voxel_size_m
            if gap2 <= lim * lim:
                a.append([inverse[k]])
                b.append([inverse[j]])
    n, vlabel = _components(ukeys.size, np.concatenate(a), np.concatenate(b))
    if cfg.merge_gap_m >= 0.0 and n > 1:
        label = vlabel[inverse]
        lo = np.array([pts[label == c].min(axis=0) for c in range(n)])
        hi = np.array([pts[label == c].max(axis=0) for c in range(n)])
        g = cfg.merge_gap_m
        small = np.flatnonzero((hi[:, 0] - lo[:, 0] <= cfg.merge_max_footprint_m)
                               & (hi[:, 1] - lo[:, 1] <= cfg.merge_max_footprint_m))
        ja, jb = [], []
        for i in small:
            for j in small[small > i]:
                if (lo[i, 0] <= hi[j, 0] + g and lo[j, 0] <= hi[i, 0] + g
                        and lo[i, 1] <= hi[j, 1] + g and lo[j, 1] <= hi[i, 1] + g
                        and max(lo[i, 2] - hi[j, 2], lo[j, 2] - hi[i, 2])
                        <= cfg.merge_vertical_gap_m):
                    ja.append(i)
                    jb.append(j)
        if ja:
            n, comp = _components(n, np.array(ja), np.array(jb))
            vlabel = comp[vlabel]
    return idx, vlabel[inverse], inverse, vlabel, ukeys, n


def _assert_same(xyz, select, ri, cfg):
    cl = cluster(xyz, select, ri, cfg)
    idx, label, inverse, vlabel, ukeys, n = _reference(xyz, select, ri, cfg)
    assert cl.n_clusters == n
    for got, want in ((cl.point_index, idx), (cl.label, label), (cl.point_voxel, inverse),
                      (cl.voxel_label, vlabel), (cl.voxel_keys, ukeys)):
        assert got.dtype == np.int64
        assert np.array_equal(got, want)


def _random_cloud(rng, m, spread_m):
    xyz = (rng.normal(size=(m, 3)) * spread_m).astype(np.float32)
    ring = rng.integers(0, 16, m).astype(np.uint16)
    ri = project(xyz, np.zeros(m, np.float32), ring, azimuth_resolution_deg=0.2,
                 min_range_m=0.0, max_range_m=1e9)
    return xyz, rng.random(m) < 0.8, ri


@pytest.mark.parametrize('spread_m', [0.6, 4.0, 30.0])
@pytest.mark.parametrize('voxel_size_m', [0.02, 0.25, 1.3])
def test_cluster_equals_the_plain_reference_on_random_clouds(spread_m, voxel_size_m) -> None:
    rng = np.random.default_rng(int(spread_m * 10 + voxel_size_m * 100))
    for trial in range(4):
        xyz, select, ri = _random_cloud(rng, int(rng.integers(2, 1500)), spread_m)
        if trial == 1:  # points on voxel edges
            xyz = (np.round(xyz / voxel_size_m) * voxel_size_m).astype(np.float32)
        cfg = ClusteringConfig(voxel_size_m=voxel_size_m,
                               merge_gap_m=(0.15, -1.0, 0.5, 0.0)[trial],
                               merge_max_footprint_m=(1.2, 1.2, 20.0, 2.0)[trial],
                               vertical_gap_factor=(1.6, 1.6, 0.0, 4.0)[trial])
        _assert_same(xyz, select, ri, cfg)


def test_cluster_equals_the_plain_reference_far_off_and_wide() -> None:
    # Beyond what 31 bits hold (2 km at 2 cm voxels) and beyond the packed keys' 21 bits.
    rng = np.random.default_rng(5)
    for shift in (2000.0, 1e5):
        xyz, select, ri = _random_cloud(rng, 800, 3.0)
        xyz[:400, 0] += np.float32(shift)
        _assert_same(xyz, select, ri, ClusteringConfig(voxel_size_m=0.02))


def test_cluster_equals_the_plain_reference_on_a_site_revolution() -> None:
    scene = Scene(sensor_height_m=2.0,
                  boxes=[worker(4 + i * 1.5, (-1) ** i * (2 + i)) for i in range(4)]
                  + [Box(12, 6, 2.5, 6.5, 3.0, 0.4, kind='truck'),
                     Box(20, 0, 1, 30, 6, kind='wall')])
    pts = revolution(scene, seed=0, dropout=0.1)[0]
    xyz = np.stack([pts['x'], pts['y'], pts['z']], axis=1).astype(np.float32)
    ri = project(xyz, pts['intensity'], pts['ring'], azimuth_resolution_deg=0.2,
                 min_range_m=0.5, max_range_m=100.0)
    select = ri.valid & (xyz[:, 2] > 0.2 - scene.sensor_height_m)
    for cfg in (ClusteringConfig(), dataclasses.replace(ClusteringConfig(), voxel_size_m=0.1)):
        _assert_same(xyz, select, ri, cfg)
