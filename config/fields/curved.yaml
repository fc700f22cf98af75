# A 1.6 ha field whose north edge is an arc of radius 150 m (21 vertices, 4.2 deg apart: a
# road's or a river's bend), odom frame [m]: 200 m along the straight south edge, 90 m deep at
# the arc's apex. The curved-swaths example (docs/fields.md, "Curved swaths"):
#   tractor-sil plan config/fields/curved.yaml --swaths curved --out runs/curved
name: curved
boundary:
  - [0.0, 0.0]
  - [200.0, 0.0]
  - [200.0, 51.803]
  - [191.583, 58.797]
  - [182.678, 65.158]
  - [173.333, 70.852]
  - [163.597, 75.851]
  - [153.523, 80.126]
  - [143.165, 83.655]
  - [132.576, 86.42]
  - [121.814, 88.405]
  - [110.936, 89.601]
  - [100.0, 90.0]
  - [89.064, 89.601]
  - [78.186, 88.405]
  - [67.424, 86.42]
  - [56.835, 83.655]
  - [46.477, 80.126]
  - [36.403, 75.851]
  - [26.667, 70.852]
  - [17.322, 65.158]
  - [8.417, 58.797]
  - [0.0, 51.803]
