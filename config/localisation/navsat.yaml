# robot_localization's navsat_transform_node (scripts/launch_sil.sh --localisation robot_localization):
# /tractor/gps/fix (NavSatFix of the antenna, gps_link) -> /odometry/gps (base_link's x, y in odom),
# using the antenna offset from the static base_link -> gps_link transform, the ENU yaw of
# /tractor/imu/data and the filter's /odometry/filtered. use_local_cartesian: the tangent plane
# of WGS84 at the datum, as the simulated receiver projects (no UTM scale factor).
navsat_transform:
  ros__parameters:
    use_sim_time: true
    frequency: 50.0                  # [Hz]
    delay: 1.0                       # [s] before the first transform is computed
    magnetic_declination_radians: 0.0
    yaw_offset: 0.0                  # the IMU reports ENU yaw (0 = east)
    zero_altitude: true
    use_local_cartesian: true
    broadcast_cartesian_transform: false
    publish_filtered_gps: false
    use_odometry_yaw: false
    # The odom frame is the ENU tangent plane at the datum (heading 0 = east), as the simulated
    # receiver projects (dynamics_node's datum_latitude/longitude; on a tractor: the field's
    # origin). With the datum given, no transform is computed from a first fix and a first yaw
    # taken at slightly different instants while the tractor turns (that rotated the frame by
    # 0.4 deg, 0.7 m at 100 m, in the straight scenario).
    wait_for_datum: true
    datum: [52.0, 5.6, 0.0]          # latitude, longitude [deg], heading of the odom x axis (0: east) [rad]
