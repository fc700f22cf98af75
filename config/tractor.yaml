# Parameters of the three tractor SIL nodes, in the ROS 2 format (node: ros__parameters:).
# Read by the rclpy nodes (--params-file, scripts/launch_sil.sh) and by tractor-sil run.
# Every value is validated against its declared type and range; an unknown key is an error.
# Units are SI (REP-103); angles in radians. scenario_file is set by the launchers.

dynamics_node:
  ros__parameters:
    scenario_file: ""  # Scenario YAML whose initial_pose starts the tractor; empty: (0, 0), yaw pi/2; a string
    model: "dynamic"  # Plant model: dynamic (eqs. 11-14 with servo) or kinematic (eq. 1); one of 'dynamic', 'kinematic'
    physics_dt: 0.01  # Fixed RK4 step; a number in (0, 0.1] s
    publish_rate: 50.0  # Rate of /tractor/odom and /tractor/joint_states; a number in (0, 1000] Hz
    real_time_factor: 1.0  # Simulated seconds per wall-clock second (ROS node only); a number in (0, 1000]
    publish_clock: true  # Publish /clock every physics step (the node owns simulated time); a boolean
    command_timeout: 0.5  # Commands older than this stop the tractor (watchdog); a number in (0, 60] s
    m_p: 595.0  # Mass of the tractor (Table 2); a number in (0, 100000] kg
    m_w: 90.0  # Mass of one wheel (Table 2); a number in (0, 10000] kg
    I_w: 74.4  # Moment of inertia of a wheel (Table 2); a number in (0, 10000] kg m^2
    I_theta: 247.5  # Yaw moment of inertia (Table 2); a number in (0, 1e+06] kg m^2
    inertia_from_formula: false  # Use the formula under eq. 5 for I_theta instead of Table 2; a boolean
    L_r: 1.5  # Rear axle to centre of mass (Table 2); a number in (0, 20] m
    R: 1.0  # Distance between the wheels of an axle (Table 2); a number in (0, 20] m
    wheelbase: 2.0  # L, front to rear axle (Table 2); a number in (0, 20] m
    wheel_radius: 0.5  # Rear-wheel radius (eq. 3's a); a number in (0, 5] m
    max_steer_angle: 0.6108652381980153  # Steering-angle limit |phi|; a number in (0, 1.5] rad
    max_steer_rate: 1.0  # Steering-rate limit |v2|; a number in (0, 20] rad/s
    max_speed: 3.0  # Speed-command limit |v1|; a number in (0, 30] m/s
    servo_k_v: 10.0  # Speed servo proportional gain; a number in (0, 10000] 1/s
    servo_ki_v: 25.0  # Speed servo integral gain; a number in [0, 1e+06] 1/s^2
    servo_k_sigma: 40.0  # Curvature-rate servo proportional gain; a number in (0, 10000] 1/s
    servo_ki_sigma: 400.0  # Curvature-rate servo integral gain; a number in [0, 1e+06] 1/s^2
    tau_v_max: 2000.0  # Drive torque limit; a number in (0, 1e+06] N m
    tau_sigma_max: 5000.0  # Steering torque limit; a number in (0, 1e+06] N m

planner_node:
  ros__parameters:
    scenario_file: ""  # Scenario YAML (waypoints, v_max, a_max, blend); required; a string
    publish_rate: 50.0  # Rate of /tractor/reference; a number in (0, 1000] Hz
    start_delay: 0.0  # Time from the planner's first tick to the trajectory's start; a number in [0, 3600] s
    feasible_blends: false  # Lengthen every blend until the tractor can follow it; a boolean
    feasibility_margin: 0.9  # Share of the curvature limit feasible blends may use; a number in (0, 1]
    wheelbase: 2.0  # Tractor wheelbase L, for the turning radius; a number in (0, 20] m
    max_steer_angle: 0.6108652381980153  # Tractor steering limit, for the turning radius; a number in (0, 1.5] rad
    max_steer_rate: 1.0  # Tractor steering-rate limit, for the blend's entry curvature; a number in (0, 20] rad/s
    blend_entry_time: 0.1  # Time the steering may take to reach a blend's entry curvature (0: no limit); a number in [0, 10] s
    path_spacing: 0.5  # Spacing of /tractor/planned_path on straight parts; a number in (0, 100] m
    blend_spacing: 0.02  # Spacing of /tractor/planned_path in blends; a number in (0, 10] m

controller_node:
  ros__parameters:
    controller: "paper"  # Tracking controller; one of 'paper', 'improved', 'pure_pursuit', 'stanley'
    control_rate: 50.0  # Rate of the control loop and of /tractor/cmd/*; a number in (0, 1000] Hz
    status_rate: 10.0  # Rate of /tractor/controller/status; a number in (0, 1000] Hz
    odom_timeout: 0.2  # Odometry older than this stops the tractor; a number in (0, 60] s
    reference_timeout: 0.5  # A reference older than this stops the tractor; a number in (0, 60] s
    max_reference_speed: 10.0  # A reference moving faster than this between samples is rejected; a number in (0, 1000] m/s
    use_fuzzy: true  # Self-tune the gains with Table 1 (false: plain PID at K0); a boolean
    signed_distance: true  # paper: give eq. 22 a sign (negative when the reference is behind); a boolean
    near_radius: 0.5  # paper: within this distance eq. 23 uses the reference yaw; a number in [0, 100] m
    wheelbase: 2.0  # Tractor wheelbase L (improved and baselines); a number in (0, 20] m
    max_steer_angle: 0.6108652381980153  # Steering-angle limit the controller respects; a number in (0, 1.5] rad
    max_steer_rate: 1.0  # Steering-rate limit the controller respects; a number in (0, 20] rad/s
    distance_kp0: 0.6  # paper distance loop: base proportional gain; a number in [0, 1e+06]
    distance_ki0: 0.0  # paper distance loop: base integral gain; a number in [0, 1e+06]
    distance_kd0: 0.0  # paper distance loop: base derivative gain; a number in [0, 1e+06]
    distance_kp_scale: 0.18  # paper distance loop: fuzzy correction range of Kp; a number in [0, 1e+06]
    distance_ki_scale: 0.0  # paper distance loop: fuzzy correction range of Ki; a number in [0, 1e+06]
    distance_kd_scale: 0.0  # paper distance loop: fuzzy correction range of Kd; a number in [0, 1e+06]
    distance_error_range: 3.0  # paper distance loop: error mapped to NB/PB; a number in (0, 1e+06] m
    distance_error_rate_range: 1.0  # paper distance loop: error rate mapped to NB/PB; a number in (0, 1e+06] m/s
    distance_output_limit: 2.0  # paper distance loop: output saturation; a number in (0, 1e+06] m/s
    distance_integral_limit: 20.0  # paper distance loop: integral clamp (anti-windup); a number in (0, 1e+06] m s
    distance_derivative_tau: 0.05  # paper distance loop: derivative filter time constant; a number in [0, 1e+06] s
    heading_kp0: 4.0  # paper heading loop: base proportional gain; a number in [0, 1e+06]
    heading_ki0: 0.0  # paper heading loop: base integral gain; a number in [0, 1e+06]
    heading_kd0: 3.0  # paper heading loop: base derivative gain; a number in [0, 1e+06]
    heading_kp_scale: 1.2  # paper heading loop: fuzzy correction range of Kp; a number in [0, 1e+06]
    heading_ki_scale: 0.0  # paper heading loop: fuzzy correction range of Ki; a number in [0, 1e+06]
    heading_kd_scale: 0.9  # paper heading loop: fuzzy correction range of Kd; a number in [0, 1e+06]
    heading_error_range: 1.5707963267948966  # paper heading loop: error mapped to NB/PB; a number in (0, 1e+06] rad
    heading_error_rate_range: 1.0  # paper heading loop: error rate mapped to NB/PB; a number in (0, 1e+06] rad/s
    heading_output_limit: 1.0  # paper heading loop: output saturation; a number in (0, 1e+06] rad/s
    heading_integral_limit: 1.0  # paper heading loop: integral clamp (anti-windup); a number in (0, 1e+06] rad s
    heading_derivative_tau: 0.05  # paper heading loop: derivative filter time constant; a number in [0, 1e+06] s
    improved_steer_gain: 20.0  # improved: steering-angle loop gain; a number in (0, 1e+06] 1/s
    improved_preview: 0.05  # improved: look-ahead on the reference curvature; a number in [0, 1e+06] s
    improved_speed_lead: 0.04  # improved: look-ahead on the reference speed; a number in [0, 1e+06] s
    improved_min_speed: 0.3  # improved: speed floor of the 1/v^2 gain scheduling; a number in (0, 1e+06] m/s
    along_kp0: 4.0  # improved along-track loop: base proportional gain; a number in [0, 1e+06]
    along_ki0: 0.1  # improved along-track loop: base integral gain; a number in [0, 1e+06]
    along_kd0: 0.5  # improved along-track loop: base derivative gain; a number in [0, 1e+06]
    along_kp_scale: 1.0  # improved along-track loop: fuzzy correction range of Kp; a number in [0, 1e+06]
    along_ki_scale: 0.02  # improved along-track loop: fuzzy correction range of Ki; a number in [0, 1e+06]
    along_kd_scale: 0.1  # improved along-track loop: fuzzy correction range of Kd; a number in [0, 1e+06]
    along_error_range: 0.2  # improved along-track loop: error mapped to NB/PB; a number in (0, 1e+06] m
    along_error_rate_range: 0.2  # improved along-track loop: error rate mapped to NB/PB; a number in (0, 1e+06] m/s
    along_output_limit: 1.0  # improved along-track loop: output saturation; a number in (0, 1e+06] m/s
    along_integral_limit: 0.05  # improved along-track loop: integral clamp (anti-windup); a number in (0, 1e+06] m s
    along_derivative_tau: 0.05  # improved along-track loop: derivative filter time constant; a number in [0, 1e+06] s
    lateral_kp0: 2.0  # improved lateral loop: base proportional gain; a number in [0, 1e+06]
    lateral_ki0: 0.0  # improved lateral loop: base integral gain; a number in [0, 1e+06]
    lateral_kd0: 0.0  # improved lateral loop: base derivative gain; a number in [0, 1e+06]
    lateral_kp_scale: 0.5  # improved lateral loop: fuzzy correction range of Kp; a number in [0, 1e+06]
    lateral_ki_scale: 0.0  # improved lateral loop: fuzzy correction range of Ki; a number in [0, 1e+06]
    lateral_kd_scale: 0.0  # improved lateral loop: fuzzy correction range of Kd; a number in [0, 1e+06]
    lateral_error_range: 0.2  # improved lateral loop: error mapped to NB/PB; a number in (0, 1e+06] m
    lateral_error_rate_range: 0.2  # improved lateral loop: error rate mapped to NB/PB; a number in (0, 1e+06] m/s
    lateral_output_limit: 3.0  # improved lateral loop: output saturation; a number in (0, 1e+06] 1/s^2
    lateral_integral_limit: 0.5  # improved lateral loop: integral clamp (anti-windup); a number in (0, 1e+06] m s
    lateral_derivative_tau: 0.05  # improved lateral loop: derivative filter time constant; a number in [0, 1e+06] s
    baseline_steer_gain: 20.0  # pure pursuit / Stanley: steering-angle loop gain; a number in (0, 1e+06] 1/s
    baseline_speed_gain: 1.0  # pure pursuit / Stanley: along-track feedback gain; a number in [0, 1e+06] 1/s
    baseline_lookahead_min: 1.0  # pure pursuit / Stanley: pure pursuit look-ahead at standstill; a number in (0, 1e+06] m
    baseline_lookahead_gain: 0.5  # pure pursuit / Stanley: pure pursuit look-ahead per m/s; a number in [0, 1e+06] s
    baseline_stanley_gain: 6.0  # pure pursuit / Stanley: Stanley cross-track gain; a number in [0, 1e+06] 1/s
    baseline_stanley_softening: 0.5  # pure pursuit / Stanley: Stanley speed softening; a number in (0, 1e+06] m/s
