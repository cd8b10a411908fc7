# Papers' experiment 3.2: a simulated construction site seen from a fixed VLP-16 at its edge,
# 1.3 m high. A backhoe digs a pit and dumps into a parked truck; four workers with iBeacons.
name: fixed_site
description: Fixed scanner (1.3 m) at the site edge, backhoe working, four tagged workers.
duration_s: 60.0
seed: 1
sensor:
  mount: fixed
  x: 0.0
  y: 0.0
  height_m: 1.3
  yaw_deg: 0.0
  rpm: 600.0
  return_mode: strongest
ground: {z: 0.0, reflectivity: 25.0}
pit: {x: 8.0, y: -0.8, size_x: 3.0, size_y: 2.4, depth: 1.4}
machine:
  x: 8.0
  y: 3.2
  yaw_deg: -90.0
  cycle: {dig_yaw_deg: 0.0, dump_yaw_deg: 90.0, period_s: 16.0}
statics:
  - {kind: truck, id: truck, x: 13.5, y: 4.0, yaw_deg: 90.0}
  - {kind: cone, id: cone_1, x: 6.2, y: -2.4}
  - {kind: cone, id: cone_2, x: 9.8, y: -2.4}
  - {kind: cone, id: cone_3, x: 6.2, y: 0.8}
  - {kind: cone, id: cone_4, x: 9.8, y: 0.8}
  - {kind: post, id: post_1, x: 3.0, y: -4.0}
  - {kind: post, id: post_2, x: 7.0, y: -4.0}
  - {kind: post, id: post_3, x: 11.0, y: -4.0}
ropes: [[5, 6], [6, 7]]
beacons:
  receiver: {x: 0.3, y: 0.5, z: 2.6}   # on the cab roof
workers:
  - id: w1
    worker_id: w1
    height_m: 1.72
    path:
      - {x: 3.0, y: -2.5}
      - {wait_s: 12.0}                      # banksman standing still
      - {x: 5.0, y: 0.5, speed_mps: 0.8}    # walks into the swing area (entry)
      - {wait_s: 6.0}
      - {x: 2.5, y: 2.5, speed_mps: 1.2}
      - {wait_s: 10.0}
      - {x: 3.0, y: -2.5, speed_mps: 1.0}
  - id: w2
    worker_id: w2
    height_m: 1.68
    path:
      - {x: 2.0, y: -3.2}
      - {x: 7.4, y: -3.0, speed_mps: 1.0}
      - {x: 7.4, y: -1.6, speed_mps: 0.6}   # climbs down into the pit
      - {wait_s: 18.0, posture: crouching}  # working in the pit
      - {x: 7.4, y: -3.0, speed_mps: 0.6}
      - {x: 2.0, y: -3.2, speed_mps: 1.1}
      - {wait_s: 20.0}
  - id: w3
    worker_id: w3
    height_m: 1.80
    path:
      - {x: 16.0, y: -1.0}
      - {x: 16.0, y: 8.0, speed_mps: 0.9}   # walks behind the truck (occluded)
      - {wait_s: 8.0}
      - {x: 16.0, y: -1.0, speed_mps: 0.9}
    loop: true
  - id: w4
    worker_id: w4
    height_m: 1.76
    path:
      - {x: 2.0, y: 6.0}
      - {wait_s: 20.0, face_deg: -90.0}     # surveyor standing still
      - {x: 11.0, y: 6.5, speed_mps: 1.3}
      - {x: 11.5, y: 1.5, speed_mps: 1.0}   # enters the motion area near the truck
      - {wait_s: 4.0}
      # back round the counterweight (inside the motion area, behind the upper structure),
      # not through the machine: the undercarriage and deck fill 1.5-2 m round the swing centre
      - {x: 10.6, y: 5.9, speed_mps: 1.3}
      - {x: 2.0, y: 6.0, speed_mps: 1.3}
