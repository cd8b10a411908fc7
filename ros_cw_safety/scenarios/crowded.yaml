# Eight people around the working backhoe (scanner on the machine): groups walking behind each
# other (mutual occlusion), one untagged visitor, two entries into the swing area.
name: crowded
description: Scanner on the backhoe, eight people (seven tagged, one untagged visitor).
duration_s: 60.0
seed: 4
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
  - {kind: cone, id: cone_3, x: 5.6, y: 1.7}
  # Site structure round the works (site cabins, a container, material stacks, hoarding):
  # what a scan matcher registers against; a bare flat site leaves the swing unobservable.
  - {kind: box, id: cabin_1, x: -12.0, y: 6.0, yaw_deg: 20.0, size_x: 6.0, size_y: 2.5, size_z: 2.6}
  - {kind: box, id: cabin_2, x: -16.0, y: -9.0, yaw_deg: -15.0, size_x: 6.0, size_y: 2.5, size_z: 2.6}
  - {kind: box, id: container, x: 14.0, y: 9.0, yaw_deg: 35.0, size_x: 6.0, size_y: 2.4, size_z: 2.6}
  - {kind: box, id: stack_1, x: 16.0, y: -14.0, yaw_deg: 5.0, size_x: 3.0, size_y: 1.2, size_z: 1.0}
  - {kind: box, id: stack_2, x: 3.0, y: 14.0, yaw_deg: 60.0, size_x: 2.0, size_y: 1.0, size_z: 1.4}
  - {kind: box, id: hoarding_n, x: 0.0, y: 20.0, yaw_deg: 0.0, size_x: 30.0, size_y: 0.1, size_z: 2.0}
  - {kind: box, id: hoarding_s, x: 0.0, y: -18.0, yaw_deg: 0.0, size_x: 30.0, size_y: 0.1, size_z: 2.0}
  - {kind: box, id: hoarding_e, x: 22.0, y: 1.0, yaw_deg: 90.0, size_x: 24.0, size_y: 0.1, size_z: 2.0}
  - {kind: box, id: hoarding_w, x: -20.0, y: 1.0, yaw_deg: 90.0, size_x: 24.0, size_y: 0.1, size_z: 2.0}
beacons:
  receiver: {x: 0.3, y: 0.5, z: 2.7}
workers:
  # a file of three walking one behind the other, radially away from the machine
  - {id: w1, worker_id: w1, height_m: 1.70, loop: true, path: [
      {x: 7.0, y: -5.0}, {x: 13.0, y: -9.0, speed_mps: 1.0}, {wait_s: 3.0},
      {x: 7.0, y: -5.0, speed_mps: 1.0}, {wait_s: 3.0}]}
  - {id: w2, worker_id: w2, height_m: 1.78, loop: true, path: [
      {x: 8.5, y: -6.0}, {x: 14.5, y: -10.0, speed_mps: 1.0}, {wait_s: 3.0},
      {x: 8.5, y: -6.0, speed_mps: 1.0}, {wait_s: 3.0}]}
  - {id: w3, worker_id: w3, height_m: 1.84, loop: true, path: [
      {x: 10.0, y: -7.0}, {x: 16.0, y: -11.0, speed_mps: 1.0}, {wait_s: 3.0},
      {x: 10.0, y: -7.0, speed_mps: 1.0}, {wait_s: 3.0}]}
  # two standing and talking, one crouching beside them
  - {id: w4, worker_id: w4, height_m: 1.75, path: [
      {x: -6.0, y: 4.0}, {wait_s: 25.0, face_deg: 0.0}, {x: -3.2, y: 2.5, speed_mps: 0.8},
      {wait_s: 6.0}, {x: -6.0, y: 4.0, speed_mps: 1.0}, {wait_s: 30.0}]}
  - {id: w5, worker_id: w5, height_m: 1.68, path: [
      {x: -5.0, y: 4.0}, {wait_s: 60.0, face_deg: 180.0}]}
  - {id: w6, worker_id: w6, height_m: 1.80, path: [
      {x: -5.5, y: 5.0}, {wait_s: 60.0, posture: crouching}]}
  # crossing paths in front of the machine, outside the swing area
  - {id: w7, worker_id: w7, height_m: 1.73, loop: true, path: [
      {x: 8.5, y: 6.0}, {x: 8.5, y: -4.0, speed_mps: 1.2}, {wait_s: 2.0},
      {x: 8.5, y: 6.0, speed_mps: 1.2}, {wait_s: 2.0}]}
  # the untagged visitor walks into the swing area behind the counterweight
  - {id: visitor, height_m: 1.77, path: [
      {x: -10.0, y: -6.0}, {x: -4.0, y: -4.5, speed_mps: 1.1}, {wait_s: 4.0},
      {x: -3.0, y: -2.5, speed_mps: 0.6}, {wait_s: 4.0}, {x: -10.0, y: -6.0, speed_mps: 1.1},
      {wait_s: 20.0}]}
