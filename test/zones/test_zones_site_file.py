"""The zones YAML: shipped files load, bad files are refused with a message naming the item."""

from __future__ import annotations

import pytest
from ros_cw_safety.errors import ConfigError
from ros_cw_safety.rosenv import config_dir
from ros_cw_safety.zones.errors import ZonesFileError
from ros_cw_safety.zones.site_file import load_site, parse_site
from shapely.geometry import Point

SQUARE = [[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0], [0.0, 0.0]]


def _doc(**zone):
    base = {'name': 'z1', 'category': 'outdoor', 'alert_level': 'CAUTION', 'polygon': SQUARE}
    base.update(zone)
    return {'zones': [base], 'derived': {'motion_area': False}}


def test_shipped_zone_files_load_with_their_fences_and_resources() -> None:
    site = load_site(config_dir() / 'zones.yaml')
    assert site.derive_motion_area and site.derive_pit
    assert [z.name for z in site.zones] == ['rear_blind_spot']
    assert site.zones[0].frame_id == 'base_link'
    hall = load_site(config_dir() / 'zones_elevator_hall.yaml')
    assert not hall.derive_motion_area
    assert {r.kind for r in hall.resources} == {'elevator_button', 'chair', 'waiting_area'}
    assert len(hall.doors) == 3


def test_point_in_configured_polygon() -> None:
    zone = parse_site(_doc()).zones[0]
    assert zone.polygon.contains(Point(1.0, 1.0))
    assert not zone.polygon.contains(Point(5.0, 1.0))


def test_self_intersecting_polygon_is_refused_by_name() -> None:
    bowtie = [[0.0, 0.0], [4.0, 4.0], [4.0, 0.0], [0.0, 4.0], [0.0, 0.0]]
    with pytest.raises(ZonesFileError, match=r"zone 'z1': invalid polygon \(Self-intersection"):
        parse_site(_doc(polygon=bowtie))


def test_open_polygon_is_refused() -> None:
    with pytest.raises(ZonesFileError, match="zone 'z1': polygon is open"):
        parse_site(_doc(polygon=SQUARE[:-1]))


def test_wrong_frame_is_refused() -> None:
    with pytest.raises(ZonesFileError, match="frame_id 'velodyne' is not supported"):
        parse_site(_doc(frame_id='velodyne'))


def test_unknown_category_and_level_are_refused() -> None:
    with pytest.raises(ZonesFileError, match="unknown category 'danger_zone'"):
        parse_site(_doc(category='danger_zone'))
    with pytest.raises(ZonesFileError, match='alert_level must be one of'):
        parse_site(_doc(alert_level='FAULT'))


def test_empty_zone_set_is_refused_and_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match='the zone set is empty'):
        parse_site({'zones': [], 'derived': {'motion_area': False, 'pit': False}})
    with pytest.raises(ZonesFileError, match='no zones key'):
        parse_site({'derived': {'motion_area': True}})


def test_duplicate_names_unknown_keys_and_bad_vertices_are_refused() -> None:
    doc = _doc()
    doc['zones'].append(dict(doc['zones'][0]))
    with pytest.raises(ZonesFileError, match="duplicate name 'z1'"):
        parse_site(doc)
    with pytest.raises(ZonesFileError, match="unknown key 'colour'"):
        parse_site(_doc(colour='red'))
    with pytest.raises(ZonesFileError, match='vertex 1 must be'):
        parse_site(_doc(polygon=[[0, 0], [1, float('nan')], [1, 1], [0, 0]]))


def test_missing_file_and_bad_yaml_name_the_file(tmp_path) -> None:
    with pytest.raises(ZonesFileError, match='cannot read zones file'):
        load_site(tmp_path / 'nope.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('zones: [\n')
    with pytest.raises(ZonesFileError, match='bad.yaml: not valid YAML'):
        load_site(bad)


def test_sensor_pose_in_plan_moves_plan_geometry_into_odom() -> None:
    doc = _doc(polygon=[[1.0, 1.0], [1.6, 1.0], [1.6, 1.6], [1.0, 1.6], [1.0, 1.0]])
    doc['sensor_pose_in_plan'] = {'x': 0.3, 'y': 0.3, 'yaw_deg': 45.0}
    doc['zones'].append({'name': 'rear', 'category': 'semi_outdoor', 'alert_level': 'CAUTION',
                         'frame_id': 'base_link', 'polygon': SQUARE})
    doc['resources'] = [{'name': 'chair_1', 'kind': 'chair', 'position': [1.3, 1.3],
                         'radius_m': 0.2}]
    site = parse_site(doc)
    # plan (1.3, 1.3) is straight ahead of a sensor at (0.3, 0.3) turned 45 deg: odom (1.414, 0)
    c = site.zones[0].polygon.centroid
    assert (c.x, c.y) == pytest.approx((2 ** 0.5, 0.0), abs=1e-9)
    r = site.resources[0].area.centroid
    assert (r.x, r.y) == pytest.approx((2 ** 0.5, 0.0), abs=1e-3)
    assert list(site.zones[1].polygon.exterior.coords) == [tuple(v) for v in SQUARE]  # machine's
    assert site.sensor_pose_in_plan == (0.3, 0.3, 45.0)
    assert 'plan coordinates' in site.describe()


@pytest.mark.parametrize('pose, match', [
    ({'x': 0.3, 'y': 0.3}, r'sensor_pose_in_plan\.yaw_deg: missing'),
    ({'x': 0.3, 'y': 'a', 'yaw_deg': 0.0}, r'sensor_pose_in_plan\.y: must be a finite number'),
    ({'x': 0.3, 'y': 0.3, 'yaw': 0.0}, r"sensor_pose_in_plan: unknown key 'yaw'"),
    ([0.3, 0.3, 45.0], r'sensor_pose_in_plan: must be a mapping'),
])
def test_bad_sensor_pose_in_plan_is_refused_by_key(pose, match) -> None:
    doc = _doc()
    doc['sensor_pose_in_plan'] = pose
    with pytest.raises(ZonesFileError, match=match):
        parse_site(doc)


def test_elevator_hall_zones_match_the_scenario_in_odom() -> None:
    """The shipped hall file, moved into odom, puts doors and seats where the scenario has them."""
    import math

    from ros_cw_safety.sim.scenario import elevator_frame, load_scenario
    from ros_cw_safety.zones.site_file import plan_to_odom

    scn = load_scenario('elevator_hall')
    hall = load_site(config_dir() / 'zones_elevator_hall.yaml')
    pose = (scn.sensor.x, scn.sensor.y, math.degrees(scn.sensor.yaw))
    assert hall.sensor_pose_in_plan == pytest.approx(pose)
    doors = {d.name: d for d in hall.doors}
    for e in scn.elevators:
        centre, n, along = elevator_frame(scn.hall, e)
        leaf = plan_to_odom(Point(*(centre + n * 0.05)), pose)
        door = doors[f'{e.id}_door']
        assert door.area.contains(leaf)
        assert door.area.length / 2 == pytest.approx(e.width + 0.3, abs=1e-6)  # 1.1 x 0.3 m
        waiting = {r.name: r for r in hall.resources}[f'{e.id}_waiting']
        assert waiting.area.contains(plan_to_odom(Point(*(centre - n * 1.0)), pose))
    chairs = [r.area for r in hall.resources if r.kind == 'chair']
    for s in scn.statics:
        if s.kind == 'chair':
            assert any(a.contains(plan_to_odom(Point(s.x, s.y), pose)) for a in chairs), \
                s.object_id
    # the sensor itself is the odom origin
    hall_zone = next(z for z in hall.zones if z.name == 'hall')
    assert hall_zone.polygon.distance(Point(0.0, 0.0)) == 0.0
    assert math.isclose(hall_zone.polygon.area, 64.0)
