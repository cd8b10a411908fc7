"""
VLP-16 constants from the VLP-16 user manual (rev. E, ch. 9), with units in the names.

Shared by the decoder (driver) and the packet encoder (simulator), so both sides of the wire
use the same numbers.
"""

from __future__ import annotations

import numpy as np

# --- UDP -----------------------------------------------------------------------------------
DATA_PORT = 2368
POSITION_PORT = 8308
DEFAULT_SENSOR_IP = '192.168.1.201'

# --- data packet layout (1206-byte UDP payload) --------------------------------------------
DATA_PACKET_SIZE = 1206
BLOCKS_PER_PACKET = 12
BLOCK_SIZE = 100  # 2 flag + 2 azimuth + 32 x 3 channel bytes
CHANNELS_PER_BLOCK = 32  # two firing sequences of 16 lasers
LASERS = 16
BLOCK_FLAG = 0xEEFF  # bytes FF EE read little-endian
TIMESTAMP_OFFSET = 1200  # uint32 LE, microseconds past the top of the hour
RETURN_MODE_OFFSET = 1204
PRODUCT_ID_OFFSET = 1205

DISTANCE_RESOLUTION_M = 0.002
AZIMUTH_RESOLUTION_DEG = 0.01

RETURN_MODE_STRONGEST = 0x37
RETURN_MODE_LAST = 0x38
RETURN_MODE_DUAL = 0x39
RETURN_MODES = (RETURN_MODE_STRONGEST, RETURN_MODE_LAST, RETURN_MODE_DUAL)

PRODUCT_VLP16 = 0x22
PRODUCT_PUCK_LITE = 0x22
PRODUCT_PUCK_HIRES = 0x24

# --- position packet (512-byte UDP payload) ------------------------------------------------
POSITION_PACKET_SIZE = 512
POSITION_TIMESTAMP_OFFSET = 198  # uint32 LE, microseconds past the hour
POSITION_PPS_OFFSET = 202  # 0 absent, 1 synchronising, 2 locked, 3 error
POSITION_NMEA_OFFSET = 206  # NUL-terminated $GPRMC sentence, up to 128 bytes
POSITION_NMEA_LENGTH = 128

# --- firing timing ---------------------------------------------------------------------------
LASER_FIRING_S = 2.304e-6  # between consecutive lasers of one firing sequence
FIRING_SEQUENCE_S = 55.296e-6  # 16 firings + recharge
BLOCK_DURATION_S = 2 * FIRING_SEQUENCE_S  # two sequences per block (single return)
PACKET_DURATION_SINGLE_S = BLOCKS_PER_PACKET * BLOCK_DURATION_S  # 1.327104 ms
PACKET_DURATION_DUAL_S = PACKET_DURATION_SINGLE_S / 2  # block pairs share one firing

RPM_MIN = 300.0
RPM_MAX = 1200.0
RPM_DEFAULT = 600.0

# --- lasers ----------------------------------------------------------------------------------
# Laser id (firing order within a sequence) -> elevation, degrees. Ids interleave down/up.
LASER_ELEVATION_DEG = np.array(
    [-15.0, 1.0, -13.0, 3.0, -11.0, 5.0, -9.0, 7.0,
     -7.0, 9.0, -5.0, 11.0, -3.0, 13.0, -1.0, 15.0]
)
# Vertical offset of each laser's origin (manual's vertical correction), millimetres.
LASER_VERTICAL_CORRECTION_MM = np.array(
    [11.2, -0.7, 9.7, -2.2, 8.1, -3.7, 6.6, -5.1,
     5.1, -6.6, 3.7, -8.1, 2.2, -9.7, 0.7, -11.2]
)
# Ring = rank of the elevation, 0 at -15 deg up to 15 at +15 deg.
LASER_RING = np.argsort(np.argsort(LASER_ELEVATION_DEG)).astype(np.uint16)
LASER_FIRING_OFFSET_S = np.arange(LASERS) * LASER_FIRING_S

MAX_RANGE_M = 100.0
MIN_RANGE_M = 0.4
