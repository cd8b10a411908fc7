# Bring-up of the excavator PC: the live graph (VLP-16 over UDP, BLE adapter via BlueZ).
#   cw-safety bringup --config config/site.yaml
# Parameters mirror each node's config dataclass: docs/parameters.md lists them all with
# units, ranges and defaults; docs/topics.md the topics. Values marked MEASURE depend on the
# machine and must be measured when the system is installed.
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
      bind_address: 0.0.0.0
      port: 2368
      position_port: 8308
      sensor_ip: 192.168.1.201       # factory address; packets from elsewhere are dropped
      frame_id: velodyne
      stamp_at: first
      min_range_m: 0.4
      max_range_m: 100.0
      stale_timeout_s: 0.5           # no packet for 0.5 s -> ERROR -> geofence FAULT

  extraction:
    executable: extraction
    ros__parameters:
      ground:
        sensor_height_m: 2.8         # MEASURE: sensor above the ground the machine stands on
      machine:
        on_machine: true             # scanner on the upper structure: bucket rule applies
        arm_azimuth_deg: 0.0         # MEASURE: direction of the boom in the sensor frame
        reach_min_m: 1.5
        reach_max_m: 9.0             # MEASURE: bucket's maximum horizontal reach from the sensor
      background:
        mode: odometry               # static map aligned by the odometry (moving scanner)

  odometry:
    executable: odometry
    ros__parameters:
      odometry:
        fixed_mount: false           # true for a scanner on a pole at the site edge (pose held)

  tracker:
    executable: tracker
    ros__parameters:
      tracker:
        association: hungarian

  ble_scanner:
    executable: ble_scanner
    ros__parameters:
      workers_file: ''               # '' = config/workers.yaml of the package
      scanner:
        adapter: ''                  # '' = first powered adapter; or e.g. hci0
        scanning_mode: active

  identity_fusion:
    executable: identity_fusion
    ros__parameters:
      antenna_x_m: 0.0               # MEASURE: BLE antenna position in the sensor frame
      antenna_y_m: 0.0

  geofence:
    executable: geofence
    ros__parameters:
      zones_file: zones.yaml
      transgression_log: ~/.ros/cw_safety/transgressions.jsonl
      sensor_diagnostics: [vlp16_driver]
      machine:
        sensor_offset_x_m: 0.8       # MEASURE: sensor relative to the swing centre
        sensor_offset_y_m: 0.6
        max_reach_m: 9.0             # MEASURE: fail-safe reach when no bucket track is fresh
        tail_swing_radius_m: 2.3     # MEASURE: counterweight swing radius

  display:
    executable: display
    ros__parameters:
      bind_address: 127.0.0.1        # the operator screen on this PC
      port: 8080
      machine:
        sensor_offset_x_m: 0.8
        sensor_offset_y_m: 0.6
        max_reach_m: 9.0
        tail_swing_radius_m: 2.3
