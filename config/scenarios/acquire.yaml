# A line acquisition: an autosteer engaged 0.85 m left of its line, rolling at 1.35 m/s (a real
# tractor's log: within 5 cm of its line about 7 s later). 'start' places the tractor relative
# to the path's first pose (docs/interfaces.md, "Line acquisition"); metrics.json's
# 'acquisition' says how the controller came onto the line. Vary it with --start-offset,
# --start-heading-error and --start-speed.
name: acquire
description: A 60 m line along +x, engaged 0.85 m left of it at 1.35 m/s (line acquisition).
start: {offset: 0.85, heading_error: 0.0, speed: 1.35}  # [m] left of the path, [rad], [m/s]
v_max: 1.35           # [m/s]
a_max: 0.5            # [m/s^2]
waypoints:            # [m], odom frame
  - [0.0, 0.0]
  - [60.0, 0.0]
