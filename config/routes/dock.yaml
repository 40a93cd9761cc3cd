# Drive past a dock, stop, back the trailer in (simulate --route config/routes/dock.yaml).
# K, the trailer's axle midpoint, in frame_id (m); final_heading: the trailer's (rad).
frame_id: odom
segments:
  - direction: forward
    waypoints: [[0.0, 0.0], [6.0, 0.0], [9.0, 3.0], [9.0, 7.0]]
  - direction: reverse
    waypoints: [[9.0, 7.0], [9.0, 3.5]]
    final_heading: 1.5708      # the trailer faces +y: it backs in along -y
