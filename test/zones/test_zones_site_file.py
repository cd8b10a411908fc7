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
