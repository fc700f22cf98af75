"""Identification of a tractor from its own bag (docs/identification.md): bag -> aligned signals
-> grey-box fits -> intervals -> a realism profile.

Only what a real tractor's bag holds is used (the commands, the measured steering angle and
wheel speed, the odometry; never the ground truth). A bag whose steering is commanded with an
angle gets its angle servo identified (:mod:`.servo_fit`); a rate-commanded one three models,
each fitted with ``scipy.optimize.least_squares``: the steering (dead time, lag, play, rate limit), the drive
(dead time, lag) and the yaw rate (yaw gain, steering offset, understeer, a slope's side slip).

A module per job, in the pipeline's order; each imports only modules above it in this list:

* :mod:`.signals` -- :class:`Signals`, what a log source gives the fits (the commands, the
  measured angle and speed, the odometry, on one clock), and the simulator's :class:`Servo`;
* :mod:`.bag` -- a rosbag2 bag read into aligned Signals (the commands on the stamps' clock);
* :mod:`.angle_bag` -- a bag of an angle-commanded steering (``/tractor/cmd/ackermann``, an
  imported log's) read into :class:`.signals.AngleSignals`, on its engaged spans;
* :mod:`.models` -- the models' building blocks: the grid and its dead time, the first-order
  lag, the play, the servo; the held-out blocks and the NRMSE;
* :mod:`.estimates` -- a parameter's estimate (its 95 % interval, or why it has none), a model's
  :class:`FitReport`, the useful half-widths and the units;
* :mod:`.fitting` -- least squares and its covariance widened for correlated residuals, the
  one-sided interval from the fit's profile, the corrected score of a noisy regressor and its
  sandwich covariance;
* :mod:`.steering`, :mod:`.drive`, :mod:`.yaw` -- the three models and their fits;
* :mod:`.servo`, :mod:`.servo_fit` -- the angle servo of an angle-commanded steering (dead time,
  a lag of first or second order, rate limit, dead band, offset) and its fit;
* :mod:`.result` -- the fits of one Signals gathered into an :class:`Identification`;
* :mod:`.report` -- the summary table and identified.yaml (the realism profile);
* :mod:`.figure` -- identify.png;
* :mod:`.pipeline` -- :func:`identify_bag`: bag -> signals -> fits -> intervals -> profile.

A new steering (or other) model is a module beside steering.py, joined in
:func:`.result.identify_signals`; a new log source is a module beside bag.py that returns
Signals. This package re-exports nothing: import a name from the module that defines it.
"""
