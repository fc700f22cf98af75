# An L-shaped (concave) field in the odom frame [m]: 120 m x 50 m with a 70 m x 50 m arm.
name: l_shape
boundary: [[0, 0], [120, 0], [120, 50], [50, 50], [50, 100], [0, 100]]
