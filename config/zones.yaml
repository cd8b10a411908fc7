# Zones of the backhoe site (papers' space subdivision), read by the geofence node at start.
#   outdoor: safe area | semi_outdoor: the machine's motion area | semi_underground: the pit
#   underground: below the pit
# Polygons are closed rings (the first vertex repeated last), metres, in frame_id:
#   odom = the site (the sensor's pose at the first revolution), base_link = swings with the
#   machine (origin at the swing centre, x along the arm).
# An invalid polygon, an unknown category or frame, or an empty zone set stops the node.
version: 1
frame_id: odom
derived:
  motion_area: true   # semi_outdoor: swept by bucket, arm and upper structure (+ swing circle)
  pit: true           # semi_underground: ground below the site level, from the point clouds
zones:
  # The counterweight side is the operator's blind spot: CAUTION there, swinging with the cab.
  - name: rear_blind_spot
    category: semi_outdoor
    alert_level: CAUTION
    frame_id: base_link
    polygon: [[-2.0, -2.0], [-5.0, -2.5], [-5.0, 2.5], [-2.0, 2.0], [-2.0, -2.0]]
  # A site-fixed fence is written in odom, e.g. a spoil heap workers must keep off:
  # - name: spoil_heap
  #   category: outdoor
  #   alert_level: CAUTION
  #   polygon: [[12.0, -3.0], [16.0, -3.0], [16.0, 1.0], [12.0, 1.0], [12.0, -3.0]]
resources: []
modifiers: []
