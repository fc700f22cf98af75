# Tuned by `tractor-sil tune config/tuning/stanley.yaml`: study 'stanley_field', trial 26 of 50, objective 0.0730345 on the search worlds.
# Load with: tractor-sil run --config THIS_FILE; TRACTOR_SIL_PARAMS=THIS_FILE scripts/launch_sil.sh; --ros-args --params-file THIS_FILE.
controller_node:
  ros__parameters:
    controller: stanley
    baseline_stanley_gain: 1.4519748098603609
    baseline_stanley_softening: 0.253444118368396
    baseline_stanley_heading_gain: 0.010299699844024957
    baseline_stanley_feedforward_gain: 0.02563595395893195
    baseline_steer_gain: 3.3718006374381106
