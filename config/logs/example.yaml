# Column map of a tractor's CSV log for `tractor-sil import-log LOG --columns MAP.yaml --out BAG`
# (and `tractor-sil export-log BAG --columns MAP.yaml --out LOG.csv`, its inverse). docs/real_logs.md
# explains each key; this one reads config/logs/example.csv, a log the simulator wrote in the
# columns, units and conventions of a typical autosteer ECU's export.
#
# Each signal: {column: NAME, unit: UNIT, scale: S, offset: O}; the value in SI is
#   unit(raw) * scale + offset        (scale -1 turns a right-positive angle into REP-103's left-positive)
# Leave out a signal the log lacks: the bag leaves it out too, and the summary names it. A
# signal whose cells are empty between its samples (logged at a lower rate) is held.
# An unknown key, column or unit is refused with the closest known one.

# The log's time: one column {column: t, unit: s | ms | us | ns | iso} (iso: ISO 8601 text such as
# 2024-05-01T12:00:00.020Z), or whole seconds and nanoseconds in two columns (absolute epoch
# time stays absolute in the bag).
time: {seconds: "t_s", nanoseconds: "t_ns"}

# The steering command the ECU sent: kind angle (unit deg | rad), curvature (unit 1/m | 1/km;
# the bag carries atan(curvature * tractor.wheelbase)) or rate (unit deg/s | rad/s).
steering_command: {column: "steer_target", unit: deg, kind: angle, scale: -1}

# The measured front-wheel steering angle (deg | rad), positive left after scale and offset.
steering_angle: {column: "steer_meas", unit: deg, scale: -1}

# Ground speed: m/s | km/h | knot | mph. Unsigned speeds take their sign from `direction`.
speed: {column: "gnss_speed", unit: km/h}
# speed_command: {column: "speed_target", unit: km/h}     # the commanded speed, if logged

# The GNSS antenna's position: {east, north, unit: m | cm | mm} in a local frame, or
# {latitude, longitude} [deg] (projected to ENU at `origin`, else at the first fix).
position: {east: "ant_e", north: "ant_n", unit: m}

# Heading (deg | rad): convention compass (0 = north, clockwise) or enu (0 = east, counter-clockwise).
# Without a heading the yaw is the direction of the antenna's track.
heading: {column: "gnss_course", unit: deg, convention: compass}

# Yaw rate (deg/s | rad/s), roll and pitch (deg | rad), wheel speed (rad/s | deg/s | rpm).
yaw_rate: {column: "gyro_z", unit: deg/s, scale: -1}
# roll: {column: "roll", unit: deg}
# pitch: {column: "pitch", unit: deg}
# wheel_speed: {column: "rear_wheel_rpm", unit: rpm}

# The system's state: the column's values that mean "engaged" (numbers or text).
engaged: {column: "state", values: [3]}
# direction: {column: "gear", reverse: [-1]}              # the values that mean reverse

# The antenna from the rear-axle centre [m] (x forward, y left, z up): the bag's odometry is the
# rear axle, the lever arm removed with the heading.
antenna: {x: 1.2, y: 0.0, z: 3.0}
tractor: {wheelbase: 2.9}                                  # [m], needed by a curvature command

# origin: {latitude: 52.0, longitude: 5.6}                 # the ENU origin of a latitude/longitude log, or
# origin: {east: 0.0, north: 0.0}                          # of an east/north one (default: the first position)
# delimiter: ";"                                           # default: sniffed from the file
# decimal: ","                                             # a decimal comma (the delimiter is another one)
max_gap: 0.5                                               # [s] a longer step splits the log into segments
