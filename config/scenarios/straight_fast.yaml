# A straight pass at 2 m/s (twice the paper's speed): a faster field pass, where a side
# slope's crab and the steering's offset show most (docs/controller.md, "On a side slope").
name: straight_fast
description: Straight line (0, 0) -> (100, 100) at 2 m/s; start heading +y.
initial_pose: {x: 0.0, y: 0.0, yaw: 1.5707963267948966}  # [m], [m], [rad] (yaw pi/2 = +y)
v_max: 2.0            # [m/s]
a_max: 1.0            # [m/s^2]
blend_half_length: 2.0  # [m] no corners here
waypoints:            # [m], odom frame
  - [0.0, 0.0]
  - [100.0, 100.0]
