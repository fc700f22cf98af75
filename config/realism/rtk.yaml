# A good RTK-GNSS/INS on flat, firm ground; a well-adjusted steering.
# Sources and reasoning:
# - RTK fixed horizontal accuracy about 1 cm (1 sigma) (e.g. u-blox ZED-F9P: 0.01 m + 1 ppm;
#   Trimble/Septentrio receivers specify 0.6-1 cm + 1 ppm); INS heading about 0.1 deg.
# - A slowly wandering bias of about 5 mm (1 sigma, 60 s correlation: multipath, base-line
#   error) and 0.05 deg on heading.
# - Output latency of tens of milliseconds (position solution plus the CAN/ROS driver): 30 ms.
# - Hydraulic steering valve: about 50 ms dead time, 0.1 s lag; drive: 0.2 s lag.
# - Steering-angle sensor (a rotary encoder on the kingpin): 0.1 deg resolution, 0.05 deg noise.
# - Tyres on firm ground still slip a little in turns: 60 kN/rad per axle.
dynamics_node:
  ros__parameters:
    sensor_position_noise: 0.01          # [m]
    sensor_heading_noise: 0.00175        # [rad] 0.1 deg
    sensor_position_bias_walk: 0.0009    # [m/sqrt(s)] steady bias 0.0009 * sqrt(60 / 2) = 5 mm
    sensor_heading_bias_walk: 0.00016    # [rad/sqrt(s)] steady 0.05 deg
    sensor_bias_time_constant: 60.0      # [s]
    sensor_speed_noise: 0.02             # [m/s]
    sensor_yaw_rate_noise: 0.002         # [rad/s] a MEMS gyro, 0.1 deg/s
    sensor_latency: 0.03                 # [s]
    steer_sensor_noise: 0.0009            # [rad] 0.05 deg
    steer_sensor_resolution: 0.0017      # [rad] 0.1 deg
    steer_dead_time: 0.05                # [s]
    steer_lag: 0.1                       # [s]
    drive_lag: 0.2                       # [s]
    cornering_stiffness_front: 60000.0   # [N/rad]
    cornering_stiffness_rear: 60000.0    # [N/rad]
# What the user identified on this tractor with a steering step (dead time + lag) and a speed
# step (the drive's lag plus the 0.04 s of the speed servo); the controller is told nothing
# else about this world.
controller_node:
  ros__parameters:
    improved_actuation_delay: 0.15           # [s]
    improved_speed_lead: 0.24               # [s] drive lag 0.2 s + servo 0.04 s
