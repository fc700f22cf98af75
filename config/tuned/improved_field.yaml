# Tuned by `tractor-sil tune config/tuning/improved.yaml`: study 'improved_field', trial 11 of 40, objective 0.0276056 on the search worlds.
# Load with: tractor-sil run --config THIS_FILE; TRACTOR_SIL_PARAMS=THIS_FILE scripts/launch_sil.sh; --ros-args --params-file THIS_FILE.
controller_node:
  ros__parameters:
    controller: improved
    improved_steer_gain: 6.50552413820078
    lateral_kp0: 1.3630783466346208
    lateral_kd0: 0.5637275487614763
    lateral_kp_scale: 0.4972812569696773
    improved_preview: 0.1614938805724357
