# Odometry accuracy scene (bench/bench_odometry_sim.py): the backhoe_swing site with the upper
# structure swinging a full 360 deg and back in one 40 s cycle (dig at -180 deg, dump at +180):
# 0-10 s dig (still), 10-20 s swing +360 deg (peak ~55 deg/s), 20-26 s dump, 26-40 s back.
name: odometry_swing360
description: Scanner on the backhoe swinging 360 deg and back, the backhoe_swing site.
duration_s: 40.0
seed: 12
sensor: {mount: machine, x: 0.6, y: 0.5, height_m: 3.0, yaw_deg: 0.0, rpm: 600.0}
ground: {z: 0.0, reflectivity: 25.0}
pit: {x: 4.0, y: 0.0, size_x: 2.6, size_y: 2.4, depth: 1.4}
machine:
  x: 0.0
  y: 0.0
  cycle: {dig_yaw_deg: -180.0, dump_yaw_deg: 180.0, period_s: 40.0}
statics:
  - {kind: truck, id: truck, x: 0.5, y: 5.6, yaw_deg: 0.0}
  - {kind: cone, id: cone_1, x: 2.4, y: -1.7}
  - {kind: cone, id: cone_2, x: 5.6, y: -1.7}
  - {kind: cone, id: cone_3, x: 5.6, y: 1.7}
  - {kind: post, id: post_1, x: -4.0, y: -7.0}
  - {kind: post, id: post_2, x: 2.0, y: -7.0}
  - {kind: post, id: post_3, x: 8.0, y: -7.0}
ropes: [[4, 5], [5, 6]]
beacons:
  receiver: {x: 0.3, y: 0.5, z: 2.7}
workers:
  - id: w1
    worker_id: w1
    height_m: 1.72
    path:
      - {x: 8.0, y: -3.5}
      - {x: 10.0, y: 3.0, speed_mps: 0.8}
      - {wait_s: 5.0}
      - {x: 8.0, y: -3.5, speed_mps: 0.8}
    loop: true
  - id: w3
    worker_id: w3
    height_m: 1.82
    path:
      - {x: -4.0, y: 8.2}
      - {x: 5.0, y: 8.2, speed_mps: 0.8}
      - {wait_s: 6.0}
      - {x: -4.0, y: 8.2, speed_mps: 0.8}
    loop: true
