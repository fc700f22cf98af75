# The servo programme (about 50 s): what `tractor-sil identify` estimates of an angle-commanded
# steering's servo (docs/real_logs.md), played through an angle interface (command_interface:
# ackermann: the controller sends the angle the programme's rates ask for, open loop from the
# angle at the start). Drive it on open, level ground with the tractor's front pointing along
# the longest free direction; measured from where the programme starts.
# - steps of 3 deg left and right at 0.3 rad/s, each held 2.5 s to settle, back to 0 from both
#   sides: the dead time, the lag and (settling from both sides) the dead band and the offset;
# - steps of 8 deg at the tractor's full steering rate (max_steer_rate, 1 rad/s by default):
#   beyond a servo's own rate limit, if it has one below the tractor's (a tractor whose
#   max_steer_rate is its servo's limit shows that limit only as a lower bound);
# - steps of 0.5 deg held 2 s: the servo settling near the centre, where a valve's dead band is;
# - a PRBS of +-4 deg: broadband, for the lag's order and the dead time.
name: servo
speed: 1.5          # [m/s] working speed
steer_rate: 0.3     # [rad/s] rate of the steering steps
area: {ahead: 90.0, behind: 10.0, left: 25.0, right: 25.0}   # [m] about the start pose (x ahead, y left)
stop_time: 1.5      # [s] the programme ends once the point 1.5 s ahead would leave the area
segments:
  - {hold: 2.0}                     # from rest to the working speed, straight
  - {steer_deg: 3.0, hold: 2.5}
  - {steer_deg: 0.0, hold: 2.5}
  - {steer_deg: -3.0, hold: 2.5}
  - {steer_deg: 0.0, hold: 2.5}
  - {steer_deg: 8.0, steer_rate: max, hold: 2.5}    # at the tractor's full steering rate
  - {steer_deg: 0.0, steer_rate: max, hold: 2.5}
  - {steer_deg: -8.0, steer_rate: max, hold: 2.5}
  - {steer_deg: 0.0, steer_rate: max, hold: 2.5}
  - {steer_deg: 0.5, hold: 2.0}     # near the centre
  - {steer_deg: 0.0, hold: 2.0}
  - {steer_deg: -0.5, hold: 2.0}
  - {steer_deg: 0.0, hold: 2.0}
  - {prbs: {amplitude_deg: 4.0, bit: 0.8, bits: 9, seed: 3}}
  - {steer_deg: 0.0, hold: 2.0}
