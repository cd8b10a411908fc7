# The papers' indoor experiment (section 3.1): an 8 m x 8 m elevator hall scanned from a fixed
# VLP-16 at 1.0 m near one corner. Everything below is in the hall plan's coordinates (corner at
# the origin, x along the elevator wall, the elevators on the north wall y = 8.0); the sensor is
# installed at plan (0.3, 0.3) turned 45 deg, and the geofence moves the geometry into odom
# (= the sensor's pose at the first revolution) at load. Heights stay relative to the sensor:
# the floor is at z = -1.0. Matches ros_cw_safety/scenarios/elevator_hall.yaml (doors 1.1 m wide
# centred at x 1.5 / 4.0 / 6.5; bench at (7.4, 2.0), chair at (7.4, 3.6)).
# Run the geofence with derived.motion_area off and staleness.require_odom false if no
# odometry runs (a fixed scanner).
version: 1
frame_id: odom
sensor_pose_in_plan: {x: 0.3, y: 0.3, yaw_deg: 45.0}
derived:
  motion_area: false   # no construction machine indoors
  pit: false
zones:
  - name: hall
    category: outdoor
    alert_level: CLEAR
    polygon: [[0.0, 0.0], [8.0, 0.0], [8.0, 8.0], [0.0, 8.0], [0.0, 0.0]]
  - name: elevator_1_fence     # 0.9 m either side of the door centre, 1.2 m into the hall
    category: semi_outdoor
    alert_level: CAUTION
    polygon: [[0.6, 6.8], [2.4, 6.8], [2.4, 8.0], [0.6, 8.0], [0.6, 6.8]]
  - name: elevator_2_fence
    category: semi_outdoor
    alert_level: CAUTION
    polygon: [[3.1, 6.8], [4.9, 6.8], [4.9, 8.0], [3.1, 8.0], [3.1, 6.8]]
  - name: elevator_3_fence
    category: semi_outdoor
    alert_level: CAUTION
    polygon: [[5.6, 6.8], [7.4, 6.8], [7.4, 8.0], [5.6, 8.0], [5.6, 6.8]]
resources:
  - {name: elevator_1_button, kind: elevator_button, position: [0.75, 7.9], radius_m: 0.2}
  - {name: elevator_2_button, kind: elevator_button, position: [3.25, 7.9], radius_m: 0.2}
  - {name: elevator_3_button, kind: elevator_button, position: [5.75, 7.9], radius_m: 0.2}
  - name: bench_1              # 0.5 m x 1.2 m bench against the east wall
    kind: chair
    polygon: [[7.15, 1.4], [7.65, 1.4], [7.65, 2.6], [7.15, 2.6], [7.15, 1.4]]
  - {name: chair_1, kind: chair, position: [7.4, 3.6], radius_m: 0.3}
  # waiting in front of a door: up to 2.0 m from the wall, 0.7 m beyond the door's edges
  # (the simulator's truth "waiting for the elevator" uses the same area)
  - name: elevator_1_waiting
    kind: waiting_area
    polygon: [[0.25, 6.0], [2.75, 6.0], [2.75, 8.0], [0.25, 8.0], [0.25, 6.0]]
  - name: elevator_2_waiting
    kind: waiting_area
    polygon: [[2.75, 6.0], [5.25, 6.0], [5.25, 8.0], [2.75, 8.0], [2.75, 6.0]]
  - name: elevator_3_waiting
    kind: waiting_area
    polygon: [[5.25, 6.0], [7.75, 6.0], [7.75, 8.0], [5.25, 8.0], [5.25, 6.0]]
modifiers:   # door leaves (y 8.02-8.08): closed when the beams hit the leaf, opened when they
             # pass into the car
  - {name: elevator_1_door, kind: elevator_door, z_min_m: -0.5, z_max_m: 1.0,
     closed_min_points: 15,
     polygon: [[0.95, 7.9], [2.05, 7.9], [2.05, 8.2], [0.95, 8.2], [0.95, 7.9]]}
  - {name: elevator_2_door, kind: elevator_door, z_min_m: -0.5, z_max_m: 1.0,
     closed_min_points: 15,
     polygon: [[3.45, 7.9], [4.55, 7.9], [4.55, 8.2], [3.45, 8.2], [3.45, 7.9]]}
  - {name: elevator_3_door, kind: elevator_door, z_min_m: -0.5, z_max_m: 1.0,
     closed_min_points: 15,
     polygon: [[5.95, 7.9], [7.05, 7.9], [7.05, 8.2], [5.95, 8.2], [5.95, 7.9]]}
