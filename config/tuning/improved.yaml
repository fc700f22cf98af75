# The improved mode's main gains: the steering-angle loop, the lateral loop's base and fuzzy
# gains and the curvature preview, on the worlds of config/tuning/pure_pursuit.yaml: the `field`
# world on the paper's three scenarios, the mass, steering calibration and start pose drawn,
# 3 seeds per trial; 6 held-out seeds after.
#   tractor-sil tune config/tuning/improved.yaml --workers 2 --out runs/tune-improved
name: improved_field
controller: improved
sampler: tpe
seed: 0
trials: 50
startup_trials: 10
parameters:
  controller_node.improved_steer_gain: {low: 5.0, high: 60.0, log: true}    # [1/s]
  controller_node.lateral_kp0: {low: 0.5, high: 8.0, log: true}             # [1/s^2]
  controller_node.lateral_kd0: {low: 0.0, high: 4.0}                        # [1/s]
  controller_node.lateral_kp_scale: {low: 0.0, high: 3.0}                   # [1/s^2]
  controller_node.improved_preview: {low: 0.0, high: 0.5}                   # [s]
evaluation:
  scenarios: [straight, curve, n_shape]
  realism: [field]
  repeats: 3                          # seeds 0, 1, 2
  seed: 0
  duration: 60.0                      # [s] per run: the slope, the RTK-float episode at 30 s, the curve's turn
  feasible_blends: true
  parameters:
    dynamics_node.plant_mass_scale: {uniform: [1.0, 1.4]}
    dynamics_node.steer_offset: {normal: [0.0, 0.003]}    # [rad]
  initial_pose:
    x: {uniform: [-0.3, 0.3]}         # [m]
    y: {uniform: [-0.3, 0.3]}         # [m]
    yaw: {normal: [0.0, 0.05]}        # [rad]
  thresholds: {max_path_error: 0.05, max_time_error: 0.5}   # [m] after 10 s: "success" in the summary
objective:
  terms:
    - {column: path_max_after_10s, statistic: p95, weight: 1.0}   # [m]: the target's own figure, the tail over the 9 runs
  penalty: {missed_goal: 1.0}         # [m] per share of runs that did not reach the goal
validation: {seed: 100, repeats: 6}   # seeds 100..105, new draws: 18 runs
