"""
Construction-site simulator with ground truth: VLP-16 packets, iBeacon adverts, truth records.

Pure Python API (no ROS, no sockets, no clock)::

    from ros_cw_safety.sim import load_scenario, Simulator

    scn = load_scenario('fixed_site')          # shipped name, or a path to a .yaml file
    sim = Simulator(scn, seed=0, t0_ns=0)      # t0_ns: host ns of sim time 0 (stamps)
    rev = sim.revolution(0.35)                 # the revolution containing sim time 0.35 s
    rev = sim.revolution_index(3)              # or by index (revolution n starts at n*60/rpm)
    rev.points        # POINT_DTYPE (N,), sensor frame 'velodyne', time rel. to rev.stamp_ns
    rev.object_index  # (N,) int32 index into rev.truth['objects'], -1 ground/pit/walls
    rev.labels        # (N,) uint8 points.LABEL_* (GROUND, WORKER, BUCKET, VEHICLE, STATIC)
    rev.truth         # the revolution's truth record (schema: ros_cw_safety.sim.truth)
    sim.n_revolutions()                        # revolutions in the scenario's duration

    # test bodies (ISO 16001-style detection-zone maps, labelled test scenes):
    sim.add_test_body(x, y, posture='crouching', height_m=1.75, object_id='probe')
    sim.clear_test_bodies()
    # an empty site around a scenario's machine and sensor: load_scenario(...) then
    # dataclasses.replace(scn, workers=()) before building the Simulator.

    sim.advertisements(t_a, t_b)               # iBeacon adverts (UDP JSON dicts) in [t_a, t_b)
    packets, t_first = sim.packets_for(rev, PacketCarry())   # (P, 1206) uint8 VLP-16 packets

Frames: the site frame has z up with the ground at z = 0 under the origin; the truth is in the
site frame; points are in the sensor frame at the sensor pose ``rev.truth['sensor_pose']``
(x, y, z, yaw; level mount). ``sensor_to_site(points_xyz, pose)`` converts.

The CLI ``cw-safety sim`` (``ros_cw_safety.sim.command``) streams the same data in real time over
UDP or writes pcap / rosbag2 / JSON lines.
"""

from __future__ import annotations

import numpy as np
from ros_cw_safety.sim.scenario import Scenario, load_scenario, parse_scenario, scenario_names
from ros_cw_safety.sim.simulator import EventTracker, PacketCarry, Revolution, Simulator
from ros_cw_safety.sim.yamlnodes import ScenarioError


def sensor_to_site(xyz: np.ndarray, pose: dict) -> np.ndarray:
    """(N, 3) sensor-frame points -> site frame, with a truth record's ``sensor_pose``."""
    c, s = np.cos(pose['yaw']), np.sin(pose['yaw'])
    x, y, z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    return np.stack([pose['x'] + c * x - s * y, pose['y'] + s * x + c * y, pose['z'] + z], axis=1)


__all__ = ['Scenario', 'ScenarioError', 'Simulator', 'Revolution', 'PacketCarry', 'EventTracker',
           'load_scenario', 'parse_scenario', 'scenario_names', 'sensor_to_site']
