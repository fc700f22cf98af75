# The paper's perfect world (the default): the controller reads the plant's exact state at
# once, the actuators do exactly what they are told (within their rate and angle limits), the
# tyres roll without sliding on flat ground, and the plant is the tractor the controller was
# configured for. Every realism parameter is listed here at that value, with its unit and range.
# A realism profile is a ROS 2 parameter file: dynamics_node holds the simulated world;
# controller_node (optional) only what a user identifies on the tractor (steering delay, drive lag).
dynamics_node:
  ros__parameters:
    sensor_position_noise: 0.0  # Localisation: white noise on x and y (1 sigma); a number in [0, 10] m
    sensor_heading_noise: 0.0  # Localisation: white noise on yaw (1 sigma); a number in [0, 1] rad
    sensor_position_bias_walk: 0.0  # Localisation: random walk of the position bias; a number in [0, 1] m/sqrt(s)
    sensor_heading_bias_walk: 0.0  # Localisation: random walk of the heading bias; a number in [0, 1] rad/sqrt(s)
    sensor_bias_time_constant: 60.0  # Localisation: the biases decay to zero with this time constant; a number in (0, 1e+06] s
    sensor_speed_noise: 0.0  # Localisation: white noise on the speed (1 sigma); a number in [0, 10] m/s
    sensor_yaw_rate_noise: 0.0  # Localisation: white noise on the yaw rate (1 sigma); a number in [0, 10] rad/s
    sensor_latency: 0.0  # Localisation: delivery delay after the instant a message describes; a number in [0, 5] s
    sensor_float_start: -1.0  # Localisation: start of an RTK-float episode (negative: none); a number in [-1, 1e+06] s
    sensor_float_duration: 0.0  # Localisation: length of the RTK-float episode; a number in [0, 1e+06] s
    sensor_float_position_noise: 0.0  # Localisation: white position noise during the RTK-float episode; a number in [0, 10] m
    sensor_seed: 0  # Seed of the localisation's noise (tractor-sil run --seed sets it); an integer in [0, 2.14748e+09]
    steer_sensor_noise: 0.0  # Steering-angle sensor: white noise on the angle in /tractor/joint_states (1 sigma); a number in [0, 0.1] rad
    steer_sensor_resolution: 0.0  # Steering-angle sensor: the smallest step it reports (0: continuous); a number in [0, 0.1] rad
    steer_dead_time: 0.0  # Steering actuator: dead time of the rate command; a number in [0, 2] s
    steer_lag: 0.0  # Steering actuator: first-order time constant; a number in [0, 5] s
    steer_backlash: 0.0  # Steering linkage play (total); a number in [0, 0.2] rad
    steer_offset: 0.0  # Steering calibration error: the wheels stand at the measured angle plus this; a number in [-0.2, 0.2] rad
    steer_servo_time_constant: 0.0  # Steering angle servo (ackermann, isobus, twist): first lag tau1 of the ECU's angle loop (0: no servo, an angle target is a move at the commanded angle velocity); a number in [0, 5] s
    steer_servo_second_time_constant: 0.0  # Steering angle servo: second lag tau2 (0: first order); a number in [0, 5] s
    steer_servo_dead_time: 0.0  # Steering angle servo: dead time Td from a target to the valve's response; a number in [0, 2] s
    steer_servo_rate_limit: 0.0  # Steering angle servo: rate limit R (0: the tractor's max_steer_rate); a number in [0, 10] rad/s
    steer_servo_dead_band: 0.0  # Steering angle servo: dead band d, half-width (the valve stays closed while |error| <= d); a number in [0, 0.1] rad
    steer_servo_offset: 0.0  # Steering angle servo: where it settles minus its target (the ECU's zero against the sensor's); a number in [-0.2, 0.2] rad
    drive_lag: 0.0  # Drive: first-order time constant of the speed command; a number in [0, 5] s
    drive_dead_time: 0.0  # Drive: dead time of the speed command; a number in [0, 2] s
    slope: 0.0  # Terrain: inclination of the field; a number in [0, 0.6] rad
    slope_downhill_azimuth: 0.0  # Terrain: direction in which the field falls, in odom; a number in [-6.3, 6.3] rad
    cornering_stiffness_front: 0.0  # Tyres: front-axle cornering stiffness (0: no slip); a number in [0, 1e+07] N/rad
    cornering_stiffness_rear: 0.0  # Tyres: rear-axle cornering stiffness (0: no slip); a number in [0, 1e+07] N/rad
    plant_mass_scale: 1.0  # Model mismatch: the plant's true masses over the configured ones; a number in [0.1, 10]
    plant_inertia_scale: 1.0  # Model mismatch: the plant's true yaw inertia over the configured one; a number in [0.1, 10]
    plant_wheelbase_scale: 1.0  # Model mismatch: the plant's true wheelbase over the configured one; a number in [0.5, 2]
controller_node:
  ros__parameters:
    improved_actuation_delay: 0.0  # an ideal steering: no delay to compensate [s]
    improved_speed_lead: 0.04  # the speed servo's lag only (the default) [s]
