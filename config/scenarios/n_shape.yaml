# Paper, Fig. 14: the letter N, straight lines and two sharp blended corners.
# With blend_half_length 2 m the corners need a 0.6 m turning radius, tighter than the
# tractor's 2.86 m: the planner warns, and --feasible-blends lengthens the blends to 10.6 m.
name: n_shape
description: Letter N (0, 0) -> (0, 100) -> (180, 0) -> (180, 100); start heading +y (paper, Figs. 14-15).
initial_pose: {x: 0.0, y: 0.0, yaw: 1.5707963267948966}  # [m], [m], [rad]
v_max: 1.0            # [m/s]
a_max: 1.0            # [m/s^2]
blend_half_length: 2.0  # [m]
waypoints:
  - [0.0, 0.0]
  - [0.0, 100.0]
  - [180.0, 0.0]
  - [180.0, 100.0]
