"""``tractor-sil validate``: the simulator checked against a log.

The log's own commands are played open-loop through the simulated tractor (the dynamics node's
logic with a realism profile's world and the bag's tractor) in windows, each restarted from the
log's state, and the simulated steering angle, yaw rate, heading and position are compared with
the logged ones (docs/real_logs.md, "Validating the simulator against a log"):

- :mod:`.log`: the bag read (commands, steering angle, odometry, engaged state, the tractor);
- :mod:`.windows`: the engaged, gap-free stretches cut into windows;
- :mod:`.simulate`: one window through the simulated tractor, after a warm-up of its actuators;
- :mod:`.result`: the NRMSE (identify's) and the drift, per window and overall;
- :mod:`.pipeline`, :mod:`.report`, :mod:`.figure`: end to end, the printed summary, validate.png.
"""
