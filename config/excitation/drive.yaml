# The drive programme (50.9 s; its run's bag 53.9 s): speed steps up and down, straight, then
# a steady turn at two speeds (the yaw gain's change with speed: understeer from tyre slip).
# Measured: 57-74 m ahead and up to 34 m to one side (left or right, by the tractor's steering
# offset and a side slope); plan for 80 m ahead and 40 m to each side (docs/identification.md).
# The area below (30 m to each side) can cut it on a tractor with an offset of 0.8 deg: copy
# this file, set `area` to the free ground and play the copy (--program my_drive.yaml).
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
