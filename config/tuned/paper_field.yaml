# Tuned by `tractor-sil tune config/tuning/paper.yaml`: study 'paper_field', trial 33 of 40, objective 0.450675 on the search worlds.
# Load with: tractor-sil run --config THIS_FILE; TRACTOR_SIL_PARAMS=THIS_FILE scripts/launch_sil.sh; --ros-args --params-file THIS_FILE.
controller_node:
  ros__parameters:
    controller: paper
    distance_error_range: 1.1021416411316225
    distance_kp_scale: 0.46451377311207
    heading_error_range: 0.5867115236357434
    heading_kp_scale: 3.491091422446517
    heading_kd_scale: 0.6511570642268526
