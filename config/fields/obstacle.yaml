# A 120 m x 80 m field with a pond (a 12 m x 10 m obstacle) in it, odom frame [m].
name: obstacle
boundary: [[0, 0], [120, 0], [120, 80], [0, 80]]
obstacles:
  - [[55, 35], [67, 35], [67, 45], [55, 45]]
