"""The offline geofence replay decides on the recorded odometry stamps, as the node does."""

from __future__ import annotations

import math

from ros_cw_safety import contract as c
from ros_cw_safety.evaluation import scorecard as sc
from ros_cw_safety.zones.config import AlertConfig, GeofenceConfig, MachineConfig
from ros_cw_safety.zones.replay import replay

REV = 100_000_000
OMEGA = 0.6  # rad/s, the backhoe_swing swing


def _recording(tracks_first: set[int]) -> sc.Recording:
    """A swinging machine (sensor on the swing centre) and, from revolution 10, a ghost on the
    arm at 3 m moving rigidly with the swing; revolutions in ``tracks_first`` deliver their
    tracks before their odometry (the geofence then holds the previous pose)."""
    rec = sc.Recording()
    for k in range(20):
        stamp, yaw = k * REV, OMEGA * k * REV * 1e-9
        odom = [{'x': 0.0, 'y': 0.0, 'yaw': yaw}]
        items = []
        if k >= 10:
            x, y = 3.0 * math.cos(yaw), 3.0 * math.sin(yaw)
            items.append({'name': 'track/94', 'id': 94, 'class': 'worker', 'x_m': x, 'y_m': y,
                          'vx_mps': -OMEGA * y, 'vy_mps': OMEGA * x, 'height_m': 2.1,
                          'confirmed': 'true', 'status': 'moving'})
        t_odom, t_tracks = stamp + 50_000_000, stamp + 60_000_000
        if k in tracks_first:
            t_odom, t_tracks = t_tracks, t_odom
        rec.add(sc.T_ODOM, stamp, t_odom, odom)
        rec.add(sc.T_TRACKS, stamp, t_tracks, items)
    return rec


def _danger(rec: sc.Recording) -> list[int]:
    cfg = GeofenceConfig(machine=MachineConfig(sensor_offset_x_m=0.0, sensor_offset_y_m=0.0,
                                               max_reach_m=5.8, operating_hold_s=600.0),
                         alert=AlertConfig())
    out = replay(rec, cfg)
    return [m.stamp_ns // REV for m in out.topic(sc.T_ALERTS)
            if any(d.get('level') == c.ALERT_DANGER for d in m.items[1:])]


def test_a_ghost_on_the_arm_is_no_agent_in_step_with_the_odometry() -> None:
    assert _danger(_recording(set())) == []


def test_tracks_before_their_odometry_do_not_turn_the_ghost_into_a_person() -> None:
    # The ghost's first revolution is decided on the previous pose: a swing of 0 rad/s
    # measured between revolutions made it a person standing still (DANGER).
    assert _danger(_recording({10, 13})) == []
