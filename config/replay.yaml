# Bring-up on a recording: the live graph with the VLP-16 driver and the BLE scanner replaced by
# a replay of a rosbag2 (sqlite3 or MCAP; points, VelodyneScan packets, beacon sightings).
#   cw-safety bringup --config config/replay.yaml
# Put your bag's path in nodes.replay.command (relative paths are from where bringup runs).
# Every node runs on the bag's /clock (use_sim_time), so stamps, track ages and alert times are
# the recording's. The graph stops when the replay ends (exit_with); add --loop to keep going.
bringup:
  domain_id: 43                # not the live graph's domain: a replay never mixes with a machine
  discovery_range: localhost
  fastdds_profile: fastdds.xml # 8 MiB shared memory for whole revolutions
  use_sim_time: true
  backoff_initial_s: 0.5
  backoff_max_s: 10.0
  stable_after_s: 30.0
  stop_timeout_s: 3.0

nodes:
  replay:
    # --wait-for-subscribers: start playing once the nodes below have subscribed (at most 15 s),
    # so the first revolutions are not published into an empty graph.
    command: [cw-safety, replay, ../shared/data/vlp16_dual_nebula, --wait-for-subscribers, '15',
              --delay, '1.0']
    restart: never
    exit_with: true
  extraction:
    executable: extraction
  odometry:
    executable: odometry
  tracker:
    executable: tracker
  identity_fusion:
    executable: identity_fusion
  geofence:
    executable: geofence
  display:
    executable: display
