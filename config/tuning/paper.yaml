# The paper's controller: the fuzzy scaling factors of both loops -- the error ranges that map to
# NB/PB (input scaling) and the correction ranges of Kp/Kd (output scaling, Table 1's deltas) --
# on the worlds of config/tuning/pure_pursuit.yaml: the `field` world on the paper's three
# scenarios, the mass, steering calibration and start pose drawn, 3 seeds per trial; 6 held-out
# seeds after.
#   tractor-sil tune config/tuning/paper.yaml --workers 2 --out runs/tune-paper
name: paper_field
controller: paper
sampler: cmaes
seed: 0
trials: 50
startup_trials: 10
parameters:
  controller_node.distance_error_range: {low: 0.3, high: 10.0, log: true}   # [m]
  controller_node.distance_kp_scale: {low: 0.0, high: 2.0}                  # [1/s]
  controller_node.heading_error_range: {low: 0.2, high: 3.0, log: true}     # [rad]
  controller_node.heading_kp_scale: {low: 0.0, high: 5.0}                   # [1/s]
  controller_node.heading_kd_scale: {low: 0.0, high: 5.0}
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
