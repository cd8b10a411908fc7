# Bring-up of the excavator PC: the live graph (VLP-16 over UDP, BLE adapter).
#   cw-safety bringup --config config/site.yaml
# Per-node ros__parameters mirror each node's config dataclass (see docs/topics.md and README).
bringup:
  domain_id: 42
  discovery_range: localhost   # the graph is invisible on the site network unless changed
  fastdds_profile: fastdds.xml # 8 MiB shared memory for whole revolutions
  use_sim_time: false
  backoff_initial_s: 0.5
  backoff_max_s: 10.0
  stable_after_s: 30.0
  stop_timeout_s: 3.0

nodes:
  vlp16_driver:
    executable: vlp16_driver
    ros__parameters:
      input: udp
      frame_id: velodyne
  extraction:
    executable: extraction
  odometry:
    executable: odometry
  tracker:
    executable: tracker
  ble_scanner:
    executable: ble_scanner
  identity_fusion:
    executable: identity_fusion
  geofence:
    executable: geofence
  display:
    executable: display
