# Tuned by `tractor-sil tune config/tuning/pure_pursuit.yaml`: study 'pure_pursuit_field', trial 19 of 50, objective 0.0402345 on the search worlds.
# Load with: tractor-sil run --config THIS_FILE; TRACTOR_SIL_PARAMS=THIS_FILE scripts/launch_sil.sh; --ros-args --params-file THIS_FILE.
controller_node:
  ros__parameters:
    controller: pure_pursuit
    baseline_lookahead_min: 0.13952224224434215
    baseline_lookahead_gain: 1.5484953447936316
    baseline_steer_gain: 3.3802978637121988
    baseline_integral_gain: 0.28660249345821204
    baseline_integral_zone: 0.03482657429149848
