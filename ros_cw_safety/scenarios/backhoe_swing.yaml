# Papers' experiment 3.3: the VLP-16 on the backhoe's upper structure, swinging with it, during
# dig-swing-dump cycles; four workers with iBeacons (the companion paper's set-up).
name: backhoe_swing
description: Scanner on the swinging backhoe, dig-swing-dump cycles, four tagged workers.
duration_s: 60.0
seed: 2
# Sensor mount (upper-structure frame: x forward along the boom, y left, swing centre on the
# ground). The model's cab is the box x -0.15..0.85, y 0.05..0.95, roof at 2.6 m, left of the
# boom (boom pivot y -0.25); the deck is 1.6 m high. The VLP-16 sits level on a 0.15 m bracket
# on the FRONT-LEFT corner of the cab roof (2.75 m): the cab roof and deck behind it return only
# the steepest lasers within ~2 m (no shadow for a person at 10 m), and the boom/arm shadows a
# narrow sector front-right (bearings ~330-345 deg from the boom direction) only while raised for
# the dump. The parked dump truck (4.5 m left of the swing centre) is a real occluder: with the
# statics in place, a body 10 m left of the machine at dig (bearings ~60-120 deg) is behind it.
# Bucket visibility is bounded by the level +-15 deg field of view: the bucket is 15-65 deg below
# the sensor over the cycle (in the pit while digging), so it is in view (>= 20 points) only
# around the dump (~10 % of revolutions; the earlier 3.0 m mount at x 0.6 y 0.5: 0 %). Seeing it
# for most of the cycle needs a downward pitch, which the simulator does not model (level mount).
sensor:
  mount: machine       # x, y, height_m in the upper-structure frame (swing centre on the ground)
  x: 0.8
  y: 0.9
  height_m: 2.75       # cab roof (2.6 m) front-left corner + 0.15 m bracket
  yaw_deg: 0.0
  rpm: 600.0
  return_mode: strongest
ground: {z: 0.0, reflectivity: 25.0}
pit: {x: 4.0, y: 0.0, size_x: 2.6, size_y: 2.4, depth: 1.4}
machine:
  x: 0.0
  y: 0.0
  yaw_deg: 0.0
  cycle: {dig_yaw_deg: 0.0, dump_yaw_deg: 95.0, period_s: 15.0}
statics:
  - {kind: truck, id: truck, x: 0.5, y: 5.6, yaw_deg: 0.0}
  - {kind: cone, id: cone_1, x: 2.4, y: -1.7}
  - {kind: cone, id: cone_2, x: 5.6, y: -1.7}
  - {kind: cone, id: cone_3, x: 5.6, y: 1.7}
  - {kind: post, id: post_1, x: -4.0, y: -7.0}
  - {kind: post, id: post_2, x: 2.0, y: -7.0}
  - {kind: post, id: post_3, x: 8.0, y: -7.0}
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
ropes: [[4, 5], [5, 6]]
beacons:
  receiver: {x: 0.3, y: 0.5, z: 2.7}
workers:
  - id: w1
    worker_id: w1
    height_m: 1.72
    path:
      - {x: 8.0, y: -3.5}
      - {wait_s: 14.0, face_deg: 160.0}     # banksman watching the bucket
      - {x: 4.2, y: -3.0, speed_mps: 0.7}   # steps into the swing area
      - {wait_s: 5.0}
      - {x: 8.5, y: -4.5, speed_mps: 1.2}
      - {wait_s: 30.0}
  - id: w2
    worker_id: w2
    height_m: 1.66
    path:
      - {x: 7.0, y: 2.5}
      - {wait_s: 6.0, posture: crouching}   # measuring at the pit edge
      - {x: 9.0, y: 5.0, speed_mps: 0.9}
      - {wait_s: 10.0}
      - {x: 7.0, y: 2.5, speed_mps: 0.9}
    loop: true
  - id: w3
    worker_id: w3
    height_m: 1.82
    path:
      - {x: -4.0, y: 8.2}
      - {x: 5.0, y: 8.2, speed_mps: 0.8}    # behind the truck (occluded from the machine)
      - {wait_s: 6.0}
      - {x: -4.0, y: 8.2, speed_mps: 0.8}
    loop: true
  - id: w4
    worker_id: w4
    height_m: 1.76
    path:
      - {x: -8.0, y: -2.0}
      - {x: -3.0, y: -6.0, speed_mps: 1.3}
      - {x: 2.0, y: -6.5, speed_mps: 1.3}
      - {wait_s: 8.0}
      - {x: -3.5, y: -3.5, speed_mps: 1.0}  # crosses behind the counterweight: in the area
      - {x: -8.0, y: -2.0, speed_mps: 1.3}
      - {wait_s: 5.0}
