# Bring-up of the simulated graph: the simulator instead of the VLP-16 and the BLE adapter.
#   cw-safety bringup --config config/sim_graph.yaml      (runs until Ctrl-C)
#   cw-safety eval --scenario backhoe_swing --out DIR      (specialises this file per run)
#
# The simulator (`sim`) sends VLP-16 UDP packets to the driver on 127.0.0.1:2368 and iBeacon
# advertisement datagrams to the fake BlueZ on 127.0.0.1:47110; the fake BlueZ owns org.bluez on
# a private dbus-daemon (unix:path=/tmp/cw_safety_sim_bluez.sock), so the real bleak backend in
# ble_scanner scans it. `cw-safety eval` replaces these defaults (and the driver's position port
# 2369) with free ports and a private socket, the domain id with a free one, and starts `sim`
# itself once the graph is up.
bringup:
  domain_id: 43
  discovery_range: localhost
  fastdds_profile: fastdds.xml
  use_sim_time: false
  backoff_initial_s: 0.5
  backoff_max_s: 5.0
  stable_after_s: 30.0
  stop_timeout_s: 3.0

nodes:
  sim:
    command: [cw-safety, sim, --scenario, backhoe_swing, --udp, '127.0.0.1:2368',
              --beacons-udp, '127.0.0.1:47110', --truth, sim_truth.jsonl]
    restart: never
  vlp16_driver:
    executable: vlp16_driver
    ros__parameters:
      input: udp
      bind_address: 127.0.0.1
      port: 2368
      position_port: 2369
      frame_id: velodyne
  extraction:
    executable: extraction
  odometry:
    executable: odometry
  tracker:
    executable: tracker
  fake_bluez:
    command: [python, -m, ros_cw_safety.ble.fake_bluez, --spawn-bus,
              /tmp/cw_safety_sim_bluez.sock, --listen, '127.0.0.1:47110']
    restart: on_failure
  ble_scanner:
    executable: ble_scanner
    env:
      DBUS_SYSTEM_BUS_ADDRESS: unix:path=/tmp/cw_safety_sim_bluez.sock
  identity_fusion:
    executable: identity_fusion
  geofence:
    executable: geofence
