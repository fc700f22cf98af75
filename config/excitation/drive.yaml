# The drive programme (about 51 s): speed steps up and down, straight, then a steady turn at
# two speeds (the yaw gain's change with speed: understeer from tyre slip). Needs about 90 m
# of straight free ground ahead of the start (docs/identification.md).
name: drive
speed: 1.0          # [m/s] working speed
steer_rate: 0.3     # [rad/s]
area: {ahead: 100.0, behind: 10.0, left: 30.0, right: 30.0}   # [m] about the start pose
stop_time: 1.5      # [s]
segments:
  - {hold: 5.0}                # from rest to 1 m/s
  - {speed: 2.0, hold: 5.0}
  - {speed: 1.0, hold: 5.0}
  - {speed: 2.5, hold: 5.0}
  - {speed: 1.5, hold: 5.0}
  - {steer_deg: 8.0, speed: 1.0, hold: 6.0}   # a steady turn, slow
  - {speed: 2.5, hold: 6.0}                   # the same turn, fast
  - {steer_deg: 0.0, speed: 1.5, hold: 3.0}
