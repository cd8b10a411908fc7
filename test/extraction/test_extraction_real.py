"""Extraction on the real VLP-16 recordings (../shared/data), against Patchwork++ as a peer."""

from __future__ import annotations

import numpy as np
import pypatchworkpp
from extraction_real import bag_revolutions, pcap_revolutions
from ros_cw_safety import contract
from ros_cw_safety import points as P
from ros_cw_safety.extraction import ExtractionConfig, Extractor
from ros_cw_safety.extraction.config import GroundConfig


def _patchwork_ground(pts: np.ndarray, sensor_height_m: float) -> np.ndarray:
    par = pypatchworkpp.Parameters()
    par.sensor_height = float(sensor_height_m)
    par.verbose = False
    pw = pypatchworkpp.patchworkpp(par)
    cloud = np.stack([pts['x'], pts['y'], pts['z'], pts['intensity']], axis=1).astype(np.float64)
    pw.estimateGround(cloud)
    out = np.zeros(pts.shape[0], dtype=bool)
    out[pw.getGroundIndices()] = True
    return out


def test_outdoor_pcap_ground_plane_is_level_within_5_deg_and_agrees_with_patchwork(
        shared_data) -> None:
    (pts, stamp), = pcap_revolutions(shared_data)[:1]
    res = Extractor(ExtractionConfig(ground=GroundConfig(sensor_height_m=1.7))).process(
        pts, stamp)
    plane = res.ground.plane
    assert res.ground.plane_fitted
    # Measured: tilt 2.8-3.1 deg, ground 1.80 m below the sensor.
    assert plane.tilt_deg < 5.0
    assert 1.5 < plane.d < 2.1
    ours = res.label == P.LABEL_GROUND
    theirs = _patchwork_ground(pts, plane.d)
    valid = res.range_image.valid
    agreement = float(np.mean(ours[valid] == theirs[valid]))
    # Measured 0.926 over all ranges (issue target 0.95, not met); within 20 m 0.963. Beyond
    # 20 m Patchwork++ calls ground points 2 m (median) to 6 m (p90) above our local ground,
    # where its outer zones' planes run through walls and vegetation (see the report).
    assert agreement >= 0.92, agreement
    near = valid & (res.range_image.range_xy_m < 20.0)
    assert float(np.mean(ours[near] == theirs[near])) >= 0.95
    # Plausible objects: several vehicles/structures and person-sized candidates, most
    # candidates within the clustering range, none below the ground.
    c = res.candidates
    assert 20 <= c.size <= 200
    assert np.count_nonzero(c['object_class'] == contract.CLASS_VEHICLE) >= 3
    assert np.all(c['height_m'] > 0.0)
    assert np.all(c['range_m'] <= 60.0 + 5.0)


def test_indoor_dual_return_bag_revolutions_extract_without_faults(shared_data) -> None:
    revs = bag_revolutions(shared_data)
    assert len(revs) >= 3
    ex = Extractor(ExtractionConfig(ground=GroundConfig(sensor_height_m=0.72, prior_band_m=0.3)))
    for pts, stamp in revs:
        res = ex.process(pts, stamp)
        assert res.label.shape == (pts.shape[0],)
        assert res.n_bad == 0
        assert set(np.unique(res.cluster_id[res.cluster_id >= 0])) <= \
            set(res.candidates['id'].tolist())
        # No level-plane assertion here: the indoor bag sees little floor (ring 0 returns
        # nothing, < 2 % of points lie below -0.4 m); its largest flat surfaces are walls and
        # furniture, so the major plane is not the floor (see the extraction report).
        assert res.ground.plane.tilt_deg < GroundConfig().max_tilt_deg + 1e-6
