"""Distance model and per-beacon smoothing of sparse, irregular RSSI samples."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ros_cw_safety.ble.ranging import (
    BeaconRanger,
    RangingConfig,
    RssiSmoother,
    distance_to_rssi,
    rssi_to_distance,
)
from ros_cw_safety.errors import ConfigError

S = 1_000_000_000


def test_distance_is_one_metre_at_tx_power_and_tenfold_per_20_db_with_n_2() -> None:
    assert rssi_to_distance(-63.0) == pytest.approx(1.0)
    assert rssi_to_distance(-83.0) == pytest.approx(10.0)
    assert rssi_to_distance(-57.0) == pytest.approx(10 ** (-6 / 20))
    assert rssi_to_distance(-93.0, -63.0, path_loss_exponent=3.0) == pytest.approx(10.0)


def test_distance_model_is_vectorised_and_inverted_by_distance_to_rssi() -> None:
    d = np.array([0.5, 1.0, 7.3, 40.0])
    assert np.allclose(rssi_to_distance(distance_to_rssi(d, -61.0), -61.0), d)


def test_smoother_weights_by_elapsed_time_not_by_sample_count() -> None:
    cfg = RangingConfig(smoothing_tau_s=2.0)
    dense, sparse = RssiSmoother(cfg), RssiSmoother(cfg)
    dense.update(0, -60)
    sparse.update(0, -60)
    for i in range(1, 41):  # 10 Hz for 4 s
        dense.update(i * S // 10, -70)
    sparse.update(4 * S, -70)  # one sample after 4 s
    expected = -60 - 10 * (1 - math.exp(-2.0))
    assert sparse.value == pytest.approx(expected, abs=0.01)
    assert abs(dense.value - sparse.value) < 1.5  # both about two time constants in


def test_smoother_restarts_after_a_long_gap() -> None:
    sm = RssiSmoother(RangingConfig(reset_after_s=10.0))
    sm.update(0, -60)
    sm.update(S, -62)
    assert sm.update(20 * S, -85) == -85.0


def test_a_single_spike_is_clipped_but_a_real_step_is_followed() -> None:
    cfg = RangingConfig(smoothing_tau_s=0.5, spike_db=8.0)
    sm = RssiSmoother(cfg)
    sm.update(0, -60)
    after_spike = sm.update(2 * S, -95)  # one shadowed advertisement
    assert after_spike >= -68.5
    sm.update(3 * S, -60)
    assert sm.value > -66
    for k in range(4, 10):  # the worker really walked away
        sm.update(k * S, -90)
    assert sm.value < -85


def test_ranger_prefers_registry_calibration_then_measured_power_then_default() -> None:
    r = BeaconRanger(RangingConfig(use_measured_power=True))
    assert r.tx_power(-61.0, -59) == -61.0
    assert r.tx_power(None, -59) == -59.0
    assert BeaconRanger(RangingConfig()).tx_power(None, -59) == -63.0
    out = BeaconRanger(RangingConfig()).add('b', 0, -83, -63.0)
    assert out.distance_m == pytest.approx(10.0)


def test_invalid_ranging_config_names_the_field() -> None:
    with pytest.raises(ConfigError, match='path_loss_exponent'):
        RangingConfig(path_loss_exponent=0.2)
