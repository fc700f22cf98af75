# An autosteer tractor whose ECU follows steering-angle targets with its own angle servo (a
# PWM-driven proportional hydraulic valve under the ECU's angle loop), with rtk's sensors.
# Use it with an angle interface (command_interface: ackermann, isobus or twist): the servo
# follows angle targets; float64's rate commands reach the plant as they are.
# Sources and reasoning:
# - The servo: a 50 Hz autosteer log of a 150 hp tractor with a hydraulic steering valve,
#   fitted with this model (docs/plant.md, "The angle servo"): about 0.1 s dead time (the
#   ECU's cycle, the valve's PWM and spool), a 0.13 s first-order lag (the angle loop's gain
#   on the cylinder), a 30 deg/s rate limit (the steering pump's flow at lock-to-lock) and a
#   0.1 deg dead band (the valve's closed centre); no offset (a calibrated sensor).
# - The rate actuator's own dead time and lag are 0: the servo takes their place.
# - Localisation, steering-angle sensor, drive and tyres as rtk.yaml (an RTK-GNSS/INS at about
#   1 cm, 30 ms latency; a 0.1 deg encoder on the kingpin; 0.2 s drive lag; 60 kN/rad tyres).
dynamics_node:
  ros__parameters:
    sensor_position_noise: 0.01          # [m]
    sensor_heading_noise: 0.00175        # [rad] 0.1 deg
    sensor_position_bias_walk: 0.0009    # [m/sqrt(s)] steady bias 5 mm
    sensor_heading_bias_walk: 0.00016    # [rad/sqrt(s)] steady 0.05 deg
    sensor_bias_time_constant: 60.0      # [s]
    sensor_speed_noise: 0.02             # [m/s]
    sensor_yaw_rate_noise: 0.002         # [rad/s] a MEMS gyro, 0.1 deg/s
    sensor_latency: 0.03                 # [s]
    steer_sensor_noise: 0.0009           # [rad] 0.05 deg
    steer_sensor_resolution: 0.0017      # [rad] 0.1 deg
    steer_dead_time: 0.0                 # [s] the servo's dead time below takes its place
    steer_lag: 0.0                       # [s] the servo's lag below takes its place
    steer_servo_time_constant: 0.13      # [s] tau1
    steer_servo_second_time_constant: 0.0  # [s] first order
    steer_servo_dead_time: 0.1           # [s] Td
    steer_servo_rate_limit: 0.5236       # [rad/s] 30 deg/s
    steer_servo_dead_band: 0.00175       # [rad] 0.1 deg (half-width)
    steer_servo_offset: 0.0              # [rad]
    drive_lag: 0.2                       # [s]
    cornering_stiffness_front: 60000.0   # [N/rad]
    cornering_stiffness_rear: 60000.0    # [N/rad]
# What the user identified on this tractor: a steering step gives the servo's dead time and
# lag, and the controller's Smith predictor is told the delay of the wheels behind a ramp of
# targets, Td + tau1 + tau2 = 0.1 + 0.13 + 0 s (tractor-sil identify writes the same sum);
# over ISOBUS the controller adds the link's own 0.05 s itself. An ECU with its own angle loop
# lags its targets, so an Ackermann (or twist) target must start from the angle the controller's
# rates ask for, not from the wheels' (which would ask for ever less while they lag).
controller_node:
  ros__parameters:
    angle_target_from: "commanded"           # the ECU runs its own angle servo
    improved_actuation_delay: 0.23           # [s] steer_servo_dead_time + time constants
    improved_speed_lead: 0.24               # [s] drive lag 0.2 s + servo 0.04 s
# The servo's rate limit is the tractor's steering rate: every node is told it (the controller
# commands no faster, the planner's feasible blends are sized for it). A controller that asked
# for 1 rad/s from wheels that turn at 30 deg/s would expect angles they never reach, and
# overshoot a line it acquires.
/**:
  ros__parameters:
    max_steer_rate: 0.5236                # [rad/s] 30 deg/s, = steer_servo_rate_limit
