# Pure pursuit's look-ahead (L = lookahead_min + lookahead_gain * v), its steering-angle loop's
# gain and its integral correction of the cross-track error (gain and learning zone; its clamp
# stays at the default 0.1 rad), for the `field` world on the paper's three scenarios: the
# tractor's mass, steering calibration and start pose drawn as in
# config/sweeps/field_study.yaml, 3 seeds per trial
# (9 runs of 60 s), 50 trials; then the best gains and the defaults on 6 held-out seeds (18 runs each).
#   tractor-sil tune config/tuning/pure_pursuit.yaml --workers 2 --out runs/tune-pp
name: pure_pursuit_field
controller: pure_pursuit
sampler: tpe
seed: 0
trials: 50
startup_trials: 10
parameters:
  controller_node.baseline_lookahead_min: {low: 0.05, high: 6.0, log: true}   # [m]
  controller_node.baseline_lookahead_gain: {low: 0.0, high: 2.0}             # [s]
  controller_node.baseline_steer_gain: {low: 0.5, high: 60.0, log: true}      # [1/s] steering-angle loop
  controller_node.baseline_integral_gain: {low: 0.0, high: 0.6}              # [rad/(m s)] 0 (the default): no integral
  controller_node.baseline_integral_zone: {low: 0.02, high: 0.5, log: true}  # [m] learns only this near the line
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
