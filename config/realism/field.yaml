# A typical working day: a sloping field, worn linkage, a heavier tractor than configured,
# and the RTK fix lost for a few seconds.
# Sources and reasoning:
# - RTK-INS at 2 cm / 0.2 deg (1 sigma) with a 1 cm wandering bias: a field edge with trees,
#   some multipath.
# - One RTK-float episode of 5 s (at 30 s): decimetre-level position, as receivers report
#   float solutions (typically 0.1-0.5 m); the covariance of /tractor/odom says so.
# - 50 ms latency; hydraulic steering with 0.1 s dead time, 0.2 s lag, 0.5 deg play in the
#   linkage and a 0.3 deg calibration offset; drive lag 0.3 s.
# - Steering-angle sensor: 0.1 deg resolution, 0.1 deg noise (vibration).
# - An 8 deg side slope (the field falls towards +x) on soil: cornering stiffness 30 kN/rad
#   per axle, half the firm-ground value (published tractor tyre stiffnesses on soil are
#   20-60 kN/rad); the extended kinematic model with sideslip angles (docs/plant.md).
# - Ballast, a mounted implement: 30 % more mass (and yaw inertia) than the controller and the
#   planner are configured with.
dynamics_node:
  ros__parameters:
    sensor_position_noise: 0.02          # [m]
    sensor_heading_noise: 0.0035         # [rad] 0.2 deg
    sensor_position_bias_walk: 0.0018    # [m/sqrt(s)] steady bias 1 cm
    sensor_heading_bias_walk: 0.0003     # [rad/sqrt(s)] steady 0.1 deg
    sensor_bias_time_constant: 60.0      # [s]
    sensor_speed_noise: 0.03             # [m/s]
    sensor_yaw_rate_noise: 0.003         # [rad/s]
    sensor_latency: 0.05                 # [s]
    sensor_float_start: 30.0             # [s]
    sensor_float_duration: 5.0           # [s]
    sensor_float_position_noise: 0.15    # [m]
    steer_sensor_noise: 0.0017            # [rad] 0.1 deg
    steer_sensor_resolution: 0.0017      # [rad] 0.1 deg
    steer_dead_time: 0.1                 # [s]
    steer_lag: 0.2                       # [s]
    steer_backlash: 0.0087               # [rad] 0.5 deg
    steer_offset: 0.0052                 # [rad] 0.3 deg
    drive_lag: 0.3                       # [s]
    slope: 0.1396                        # [rad] 8 deg
    slope_downhill_azimuth: 0.0          # [rad] the field falls towards +x
    cornering_stiffness_front: 30000.0   # [N/rad]
    cornering_stiffness_rear: 30000.0    # [N/rad]
    plant_mass_scale: 1.3
    plant_inertia_scale: 1.3
# What the user identified on this tractor with a steering step (dead time + lag) and a speed
# step (the drive's lag plus the 0.04 s of the speed servo); the controller is told nothing
# else about this world.
controller_node:
  ros__parameters:
    improved_actuation_delay: 0.3           # [s]
    improved_speed_lead: 0.34               # [s] drive lag 0.3 s + servo 0.04 s
