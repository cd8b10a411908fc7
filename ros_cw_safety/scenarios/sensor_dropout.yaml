# The backhoe_swing site with the LiDAR silent for 3 s mid-run (cable fault): no packets at all.
# The graph must show FAULT, never all-clear, and recover when packets return.
name: sensor_dropout
description: Scanner on the backhoe; the VLP-16 sends nothing from 15 s to 18 s.
duration_s: 40.0
seed: 3
sensor: {mount: machine, x: 0.6, y: 0.5, height_m: 3.0, rpm: 600.0}
pit: {x: 4.0, y: 0.0, size_x: 2.6, size_y: 2.4, depth: 1.4}
machine:
  x: 0.0
  y: 0.0
  cycle: {dig_yaw_deg: 0.0, dump_yaw_deg: 95.0, period_s: 15.0}
statics:
  - {kind: truck, id: truck, x: 0.5, y: 5.6}
  - {kind: cone, id: cone_1, x: 2.4, y: -1.7}
  - {kind: cone, id: cone_2, x: 5.6, y: -1.7}
  # Site structure round the works (site cabins, a container, material stacks, hoarding):
  # what a scan matcher registers against; a bare flat site leaves the swing unobservable.
  - {kind: box, id: cabin_1, x: -12.0, y: 6.0, yaw_deg: 20.0, size_x: 6.0, size_y: 2.5, size_z: 2.6}
  - {kind: box, id: cabin_2, x: -13.0, y: -6.0, yaw_deg: -15.0, size_x: 6.0, size_y: 2.5, size_z: 2.6}
  - {kind: box, id: container, x: 14.0, y: 9.0, yaw_deg: 35.0, size_x: 6.0, size_y: 2.4, size_z: 2.6}
  - {kind: box, id: stack_1, x: 12.0, y: -10.0, yaw_deg: 5.0, size_x: 3.0, size_y: 1.2, size_z: 1.0}
  - {kind: box, id: stack_2, x: 3.0, y: 14.0, yaw_deg: 60.0, size_x: 2.0, size_y: 1.0, size_z: 1.4}
  - {kind: box, id: hoarding_n, x: 0.0, y: 20.0, yaw_deg: 0.0, size_x: 30.0, size_y: 0.1, size_z: 2.0}
  - {kind: box, id: hoarding_s, x: 0.0, y: -18.0, yaw_deg: 0.0, size_x: 30.0, size_y: 0.1, size_z: 2.0}
  - {kind: box, id: hoarding_e, x: 22.0, y: 1.0, yaw_deg: 90.0, size_x: 24.0, size_y: 0.1, size_z: 2.0}
  - {kind: box, id: hoarding_w, x: -20.0, y: 1.0, yaw_deg: 90.0, size_x: 24.0, size_y: 0.1, size_z: 2.0}
beacons:
  receiver: {x: 0.3, y: 0.5, z: 2.7}
dropouts:
  - {start_s: 15.0, duration_s: 3.0}
workers:
  - id: w1
    worker_id: w1
    path:
      - {x: 8.0, y: -3.5}
      - {wait_s: 10.0}
      - {x: 4.5, y: -3.0, speed_mps: 0.6}   # enters the swing area during the dropout
      - {wait_s: 8.0}
      - {x: 8.5, y: -4.5, speed_mps: 1.0}
      - {wait_s: 20.0}
  - id: w2
    worker_id: w2
    height_m: 1.65
    path:
      - {x: -7.0, y: 3.0}
      - {x: -7.0, y: -3.0, speed_mps: 0.8}
      - {wait_s: 6.0}
      - {x: -7.0, y: 3.0, speed_mps: 0.8}
    loop: true
  - id: w3
    worker_id: w3
    height_m: 1.80
    path:
      - {x: 9.0, y: 4.0}
      - {wait_s: 40.0, posture: crouching}
