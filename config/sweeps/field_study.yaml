# The study a user deciding whether a controller is ready for the field would run: all four
# controllers, the rtk and field worlds, the paper's three scenarios, with the tractor's mass,
# the slope and the start pose drawn from their ranges, 20 seeds each (480 runs; about 15 min
# with 2 workers here, or give it a Dask cluster with --scheduler).
name: field_study
scenarios: [straight, curve, n_shape]
controllers: [paper, improved, pure_pursuit, stanley]
realism: [rtk, field]
repeats: 20
feasible_blends: true
parameters:
  dynamics_node.plant_mass_scale: {uniform: [1.0, 1.4]}      # ballast and implement
  dynamics_node.steer_offset: {normal: [0.0, 0.003]}         # [rad] steering calibration
initial_pose:
  x: {uniform: [-0.3, 0.3]}                                  # [m]
  y: {uniform: [-0.3, 0.3]}                                  # [m]
  yaw: {normal: [0.0, 0.05]}                                 # [rad]
thresholds: {max_path_error: 0.05, max_time_error: 0.5}      # [m], after the first 10 s
record: none              # failures: re-run the failing ones with a bag (here: every paper run, its
                          #   2 m lag fails the time threshold; ~10 MB a bag), for a look in Foxglove
