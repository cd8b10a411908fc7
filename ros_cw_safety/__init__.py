"""ros_cw_safety: LiDAR + BLE worker safety for excavators (Nakagawa et al. method)."""

__version__ = '0.1.0'
