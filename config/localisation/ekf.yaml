# robot_localization's ekf_node for the tractor (scripts/launch_sil.sh --localisation robot_localization).
# Fuses the wheel odometry (speed, yaw rate), the IMU (ENU yaw, yaw rate) and the GNSS fix as
# navsat_transform_node turns it into odom coordinates (/odometry/gps: x, y); publishes
# /odometry/filtered (the controller's odometry, remapped) and the odom -> base_link transform
# (the dynamics node then leaves that edge alone: one publisher per transform, REP-105).
# Units SI, frames REP-105; every sensor's covariance comes with its message.
ekf_filter_node:
  ros__parameters:
    use_sim_time: true
    frequency: 50.0            # [Hz] the rate of /odometry/filtered: the controller answers each one
    sensor_timeout: 0.2        # [s] a sensor silent this long is predicted through
    two_d_mode: true           # a tractor on a field: x, y, yaw only
    publish_tf: true           # odom -> base_link
    map_frame: map
    odom_frame: odom
    base_link_frame: base_link
    world_frame: odom
    transform_time_offset: 0.0
    print_diagnostics: true
    #            x      y      z      roll   pitch  yaw    vx     vy     vz     vroll  vpitch vyaw   ax     ay     az
    odom0: /tractor/wheel/odometry
    odom0_config: [false, false, false, false, false, false, true,  true,  false, false, false, true,  false, false, false]
    odom0_queue_size: 10
    imu0: /tractor/imu/data
    imu0_config:  [false, false, false, false, false, true,  false, false, false, false, false, true,  false, false, false]
    imu0_relative: false       # the IMU's yaw is absolute (ENU), as navsat_transform_node needs it
    imu0_remove_gravitational_acceleration: true
    imu0_queue_size: 10
    odom1: /odometry/gps
    odom1_config: [true,  true,  false, false, false, false, false, false, false, false, false, false, false, false, false]
    odom1_queue_size: 10
    odom1_differential: false
    # navsat_transform_node's first /odometry/gps, sent before its transform is set, was seen
    # 5000 km off: a fix that far from the filter's estimate (Mahalanobis distance) is refused.
    odom1_pose_rejection_threshold: 10.0
