# Paper, Fig. 12: two straight lines joined by one blended corner (eqs. 18-21).
name: curve
description: Corner (0, 0) -> (30, 20) -> (60, 0); start heading +y (paper, Figs. 12-13).
initial_pose: {x: 0.0, y: 0.0, yaw: 1.5707963267948966}  # [m], [m], [rad]
v_max: 1.0            # [m/s]
a_max: 1.0            # [m/s^2]
blend_half_length: 2.0  # [m] l1 of eq. 21; the paper does not state its value
waypoints:
  - [0.0, 0.0]
  - [30.0, 20.0]
  - [60.0, 0.0]
