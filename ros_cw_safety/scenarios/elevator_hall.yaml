# Papers' experiment 3.1: an 8 m x 8 m elevator hall, scanner 1.0 m high in one corner.
# Pedestrians walk, wait for an elevator, get on and off, sit on a bench; three elevator doors
# open and close (modifiers). Nobody carries a beacon.
name: elevator_hall
description: Indoor elevator hall, scanner in a corner at 1.0 m, three elevators, pedestrians.
duration_s: 60.0
seed: 5
sensor: {mount: fixed, x: 0.3, y: 0.3, height_m: 1.0, yaw_deg: 45.0, rpm: 600.0}
hall: {x: 4.0, y: 4.0, size_x: 8.0, size_y: 8.0, height: 3.0}
elevators:
  - {id: elevator_1, wall: north, offset: -2.5, width: 1.1, depth: 1.6, doors: [[8.0, 16.0], [42.0, 50.0]]}
  - {id: elevator_2, wall: north, offset: 0.0, width: 1.1, depth: 1.6, doors: [[20.0, 28.0]]}
  - {id: elevator_3, wall: north, offset: 2.5, width: 1.1, depth: 1.6, doors: [[31.0, 39.0]]}
statics:
  - {kind: chair, id: bench_1, x: 7.4, y: 2.0, size_x: 0.5, size_y: 1.2, size_z: 0.45}
  - {kind: chair, id: chair_1, x: 7.4, y: 3.6}
workers:
  - id: p1           # walks in, waits for elevator 1, gets on
    path:
      - {x: 6.5, y: 0.8}
      - {x: 1.5, y: 6.6, speed_mps: 1.2}
      - {wait_s: 3.5, face_deg: 90.0}
      - {x: 1.5, y: 8.9, speed_mps: 1.0}
      - {wait_s: 60.0, face_deg: -90.0}
  - id: p2           # gets off elevator 1, sits on the bench, later takes elevator 3
    start_s: 8.8
    path:
      - {x: 1.8, y: 9.0}
      - {x: 1.8, y: 6.5, speed_mps: 1.0}
      - {x: 7.0, y: 2.0, speed_mps: 1.1}
      - {wait_s: 10.0, posture: sitting, face_deg: 180.0}
      - {x: 6.5, y: 6.8, speed_mps: 1.0}
      - {wait_s: 1.0, face_deg: 90.0}
      - {x: 6.5, y: 8.9, speed_mps: 0.9}
      - {wait_s: 60.0}
  - id: p3           # walks across the hall and back
    loop: true
    path:
      - {x: 1.0, y: 3.0}
      - {x: 6.0, y: 5.0, speed_mps: 1.3}
      - {wait_s: 2.0}
      - {x: 1.0, y: 3.0, speed_mps: 1.3}
      - {wait_s: 4.0}
  - id: p4           # waits long in front of elevator 2, gets on
    path:
      - {x: 5.5, y: 1.5}
      - {x: 4.0, y: 6.5, speed_mps: 0.9}
      - {wait_s: 15.0, face_deg: 90.0}
      - {x: 4.0, y: 8.9, speed_mps: 0.8}
      - {wait_s: 60.0}
  - id: p5           # gets off elevator 2 and waits by the wall
    start_s: 20.5
    path:
      - {x: 4.2, y: 9.0}
      - {x: 4.5, y: 6.0, speed_mps: 1.0}
      - {x: 2.5, y: 1.5, speed_mps: 1.1}
      - {wait_s: 60.0, face_deg: 45.0}
