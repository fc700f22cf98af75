# The steering programme (63.5 s; its run's bag 66.5 s): everything `tractor-sil identify`
# estimates from one bag. Drive it on open, level ground if you can (a slope is estimated too,
# but costs accuracy), with the tractor's front pointing along the longest free direction; the
# area is measured from where the programme starts. Measured: 47-61 m ahead, up to 30 m to the
# left (the U-turn) and 21 m to the right; plan for 65 m ahead, 35 m left and 25 m right
# (docs/identification.md). The area below (30 m left) can cut it on a tractor with an offset
# of -0.8 deg: copy this file, set `area` to the free ground and play the copy.
# - the start from rest and two speed steps: the drive's dead time and lag;
# - steps of 3 and 6 deg left and right, each held 2.5 s to settle (the steering's dead time,
#   lag and the play in the linkage at every reversal); one at the tractor's full rate;
# - a U-turn at 15 deg: the yaw rate at a steady angle over half a circle of headings (the
#   steering offset apart from a side slope, and the yaw gain);
# - a PRBS of +-4 deg: broadband, for the lag and dead time.
name: steering
speed: 1.5          # [m/s] working speed
steer_rate: 0.3     # [rad/s] rate of the steering steps
area: {ahead: 80.0, behind: 10.0, left: 30.0, right: 30.0}   # [m] about the start pose (x ahead, y left)
stop_time: 1.5      # [s] the programme ends once the point 1.5 s ahead would leave the area
segments:
  - {hold: 4.0}                     # from rest to the working speed, straight
  - {steer_deg: 3.0, hold: 2.5}
  - {steer_deg: 0.0, hold: 2.5}
  - {steer_deg: -3.0, hold: 2.5}
  - {steer_deg: 0.0, hold: 2.5}
  - {steer_deg: 6.0, hold: 2.5}
  - {steer_deg: 0.0, hold: 2.5}
  - {steer_deg: -6.0, steer_rate: 1.0, hold: 2.5}   # at the tractor's full steering rate
  - {steer_deg: 0.0, hold: 2.5}
  - {steer_deg: 15.0, hold: 17.0}   # a U-turn to the left (and a bit more)
  - {steer_deg: 0.0, hold: 1.5}
  - {prbs: {amplitude_deg: 4.0, bit: 0.8, bits: 9, seed: 3}}
  - {steer_deg: 0.0, speed: 2.0, hold: 3.0}   # speed steps
  - {speed: 1.5, hold: 3.0}
