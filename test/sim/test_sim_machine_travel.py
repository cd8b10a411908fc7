"""The simulated backhoe travels with a trapezoidal speed profile (no velocity step)."""

from __future__ import annotations

import numpy as np
import pytest
from ros_cw_safety.sim.scenario import TRAVEL_RAMP_S, load_scenario
from ros_cw_safety.sim.scene import MachineModel, travel_fraction

TRAVEL = """
name: travel_profile
duration_s: 30
ground: {z: 0.0}
sensor: {mount: machine, x: 0.6, y: 0.5, height_m: 3.0}
machine:
  x: 0.0
  y: 0.0
  schedule:
    - {until_s: 2.0, mode: idle}
    - {until_s: 26.0, mode: travel, to: [24.0, 0.0]}
    - {until_s: 40.0, mode: idle}
"""


def test_travel_fraction_is_a_trapezoid_from_rest_to_rest():
    u = np.linspace(0, 1, 2001)
    s = np.array([travel_fraction(x, 0.1) for x in u])
    assert s[0] == 0 and s[-1] == pytest.approx(1.0) and np.all(np.diff(s) >= 0)
    v = np.gradient(s, u)
    assert v[0] < 0.02 and v[-1] < 0.02  # starts and ends at rest
    assert v[1000] == pytest.approx(1 / 0.9, rel=1e-3)  # cruise above the mean speed
    assert np.max(np.abs(np.diff(v))) < 0.02  # no step in speed anywhere


def test_the_machine_accelerates_for_a_second_then_cruises(tmp_path):
    f = tmp_path / 'travel.yaml'
    f.write_text(TRAVEL)
    scn = load_scenario(f)
    model = MachineModel(scn.machine, scn, scn.duration_s)
    t = np.arange(0.0, 30.0, 0.05)
    x = np.array([model.at(ti)[0][0] for ti in t])
    v = np.gradient(x, t)
    assert np.all(np.abs(v[t < 2.0]) < 1e-9) and x[-1] == pytest.approx(24.0)
    cruise = 24.0 / (24.0 - TRAVEL_RAMP_S)
    assert v[(t > 4) & (t < 24)] == pytest.approx(cruise, rel=1e-3)
    assert np.max(np.abs(np.diff(v))) / 0.05 < 1.2 * cruise / TRAVEL_RAMP_S  # bounded accel
    assert x[np.searchsorted(t, 2.5)] < 0.5 * 0.5 * cruise  # half a second in: still slow
