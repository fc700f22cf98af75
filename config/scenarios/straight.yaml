# Paper, Fig. 10: one straight line from the origin to (100, 100).
name: straight
description: Straight line (0, 0) -> (100, 100); start heading +y (paper, Figs. 10-11).
initial_pose: {x: 0.0, y: 0.0, yaw: 1.5707963267948966}  # [m], [m], [rad] (yaw pi/2 = +y)
v_max: 1.0            # [m/s]   (paper: 1 m/s)
a_max: 1.0            # [m/s^2] (paper: 1 m/s^2)
blend_half_length: 2.0  # [m] no corners here
waypoints:            # [m], odom frame
  - [0.0, 0.0]
  - [100.0, 100.0]
