# Odometry drift scene with site structure (hoarding, cabins, stacks) added to
# odometry_travel; otherwise the same. Odometry drift scene (bench/bench_odometry_sim.py): the backhoe travels 24 m along +x at
# 1 m/s past a roped-off site (posts, cones, a parked truck, two workers), then swings back and
# forth while digging at the new place; drift is measured over the travelled distance.
name: odometry_travel_site
description: Scanner on the backhoe travelling 24 m, then digging; posts, cones, a truck.
duration_s: 40.0
seed: 15
sensor: {mount: machine, x: 0.6, y: 0.5, height_m: 3.0, yaw_deg: 0.0, rpm: 600.0}
ground: {z: 0.0, reflectivity: 25.0}
pit: {x: 28.0, y: 0.0, size_x: 2.6, size_y: 2.4, depth: 1.4}
machine:
  x: 0.0
  y: 0.0
  cycle: {dig_yaw_deg: 0.0, dump_yaw_deg: 95.0, period_s: 15.0}
  schedule:
    - {until_s: 2.0, mode: idle}
    - {until_s: 26.0, mode: travel, to: [24.0, 0.0]}
    - {until_s: 40.0, mode: dig_cycle}
statics:
  - {kind: truck, id: truck, x: 14.0, y: 7.0, yaw_deg: 0.0}
  - {kind: cone, id: cone_1, x: 6.0, y: -3.0}
  - {kind: cone, id: cone_2, x: 18.0, y: -3.0}
  - {kind: cone, id: cone_3, x: 30.0, y: 3.0}
  - {kind: post, id: post_1, x: -4.0, y: -7.0}
  - {kind: post, id: post_2, x: 4.0, y: -7.0}
  - {kind: post, id: post_3, x: 12.0, y: -7.0}
  - {kind: post, id: post_4, x: 20.0, y: -7.0}
  - {kind: post, id: post_5, x: 28.0, y: -7.0}
  - {kind: post, id: post_6, x: 36.0, y: -7.0}
  - {kind: box, id: container, x: 34.0, y: 8.0, yaw_deg: 10.0, size_x: 6.0, size_y: 2.4, size_z: 2.6}
  - {kind: box, id: cabin_1, x: -10.0, y: 8.0, yaw_deg: 20.0, size_x: 6.0, size_y: 2.5, size_z: 2.6}
  - {kind: box, id: cabin_2, x: 8.0, y: 12.0, yaw_deg: -10.0, size_x: 6.0, size_y: 2.5, size_z: 2.6}
  - {kind: box, id: stack_1, x: 6.0, y: -11.0, yaw_deg: 5.0, size_x: 3.0, size_y: 1.2, size_z: 1.0}
  - {kind: box, id: stack_2, x: 24.0, y: -12.0, yaw_deg: 30.0, size_x: 2.0, size_y: 1.0, size_z: 1.4}
  - {kind: box, id: stack_3, x: 40.0, y: -4.0, yaw_deg: 70.0, size_x: 3.0, size_y: 1.5, size_z: 1.2}
  - {kind: box, id: hoarding_n1, x: 0.0, y: 16.0, yaw_deg: 0.0, size_x: 30.0, size_y: 0.1, size_z: 2.0}
  - {kind: box, id: hoarding_n2, x: 30.0, y: 16.0, yaw_deg: 0.0, size_x: 30.0, size_y: 0.1, size_z: 2.0}
  - {kind: box, id: hoarding_s1, x: 0.0, y: -16.0, yaw_deg: 0.0, size_x: 30.0, size_y: 0.1, size_z: 2.0}
  - {kind: box, id: hoarding_s2, x: 30.0, y: -16.0, yaw_deg: 0.0, size_x: 30.0, size_y: 0.1, size_z: 2.0}
  - {kind: box, id: hoarding_e, x: 45.0, y: 0.0, yaw_deg: 90.0, size_x: 30.0, size_y: 0.1, size_z: 2.0}
  - {kind: box, id: hoarding_w, x: -15.0, y: 0.0, yaw_deg: 90.0, size_x: 30.0, size_y: 0.1, size_z: 2.0}
ropes: [[4, 5], [5, 6], [6, 7], [7, 8], [8, 9]]
beacons:
  receiver: {x: 0.3, y: 0.5, z: 2.7}
workers:
  - id: w1
    worker_id: w1
    height_m: 1.72
    path:
      - {x: 10.0, y: -4.0}
      - {x: 22.0, y: -4.5, speed_mps: 0.8}
      - {wait_s: 10.0}
    loop: true
  - id: w2
    worker_id: w2
    height_m: 1.68
    path:
      - {x: 30.0, y: 5.0}
      - {wait_s: 40.0}
