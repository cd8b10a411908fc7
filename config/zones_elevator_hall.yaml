# The papers' indoor experiment (section 3.1): an 8 m x 8 m elevator hall scanned from a fixed
# VLP-16 at 1.0 m in one corner (odom == velodyne, so heights are relative to the sensor:
# the floor is at z = -1.0). Three elevators on the far wall; virtual fences around each one.
# Run the geofence with derived.motion_area off and staleness.require_odom false if no
# odometry runs (a fixed scanner).
version: 1
frame_id: odom
derived:
  motion_area: false   # no construction machine indoors
  pit: false
zones:
  - name: hall
    category: outdoor
    alert_level: CLEAR
    polygon: [[0.0, 0.0], [8.0, 0.0], [8.0, 8.0], [0.0, 8.0], [0.0, 0.0]]
  - name: elevator_1_fence
    category: semi_outdoor
    alert_level: CAUTION
    polygon: [[1.0, 6.8], [2.8, 6.8], [2.8, 8.0], [1.0, 8.0], [1.0, 6.8]]
  - name: elevator_2_fence
    category: semi_outdoor
    alert_level: CAUTION
    polygon: [[3.1, 6.8], [4.9, 6.8], [4.9, 8.0], [3.1, 8.0], [3.1, 6.8]]
  - name: elevator_3_fence
    category: semi_outdoor
    alert_level: CAUTION
    polygon: [[5.2, 6.8], [7.0, 6.8], [7.0, 8.0], [5.2, 8.0], [5.2, 6.8]]
resources:
  - {name: elevator_1_button, kind: elevator_button, position: [0.8, 7.9], radius_m: 0.2}
  - {name: elevator_2_button, kind: elevator_button, position: [2.95, 7.9], radius_m: 0.2}
  - {name: elevator_3_button, kind: elevator_button, position: [5.05, 7.9], radius_m: 0.2}
  - {name: chair_1, kind: chair, position: [7.4, 3.0], radius_m: 0.3}
  - {name: chair_2, kind: chair, position: [7.4, 4.0], radius_m: 0.3}
  - name: waiting_area
    kind: waiting_area
    polygon: [[1.0, 4.5], [7.0, 4.5], [7.0, 6.8], [1.0, 6.8], [1.0, 4.5]]
modifiers:   # door leaves: closed when the beams hit the leaf, opened when they pass into the car
  - {name: elevator_1_door, kind: elevator_door, z_min_m: -0.5, z_max_m: 1.0,
     closed_min_points: 15,
     polygon: [[1.4, 7.85], [2.4, 7.85], [2.4, 8.05], [1.4, 8.05], [1.4, 7.85]]}
  - {name: elevator_2_door, kind: elevator_door, z_min_m: -0.5, z_max_m: 1.0,
     closed_min_points: 15,
     polygon: [[3.5, 7.85], [4.5, 7.85], [4.5, 8.05], [3.5, 8.05], [3.5, 7.85]]}
  - {name: elevator_3_door, kind: elevator_door, z_min_m: -0.5, z_max_m: 1.0,
     closed_min_points: 15,
     polygon: [[5.6, 7.85], [6.6, 7.85], [6.6, 8.05], [5.6, 8.05], [5.6, 7.85]]}
