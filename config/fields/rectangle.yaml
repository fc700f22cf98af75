# A 100 m x 60 m rectangle in the odom frame [m] (the field of the coverage benchmarks).
name: rectangle
boundary: [[0, 0], [100, 0], [100, 60], [0, 60]]
