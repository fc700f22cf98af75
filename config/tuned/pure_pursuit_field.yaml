# Tuned by `tractor-sil tune config/tuning/pure_pursuit.yaml`: study 'pure_pursuit_field', trial 47 of 50, objective 0.0585947 on the search worlds.
# Load with: tractor-sil run --config THIS_FILE; TRACTOR_SIL_PARAMS=THIS_FILE scripts/launch_sil.sh; --ros-args --params-file THIS_FILE.
controller_node:
  ros__parameters:
    controller: pure_pursuit
    baseline_lookahead_min: 0.05029061336312783
    baseline_lookahead_gain: 1.4463404705832381
    baseline_steer_gain: 4.596292821006735
