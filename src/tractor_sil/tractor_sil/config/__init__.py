"""The inputs floor: the project's files under ``config/`` (parameter files layered as ROS layers
them, scenarios, realism profiles, excitation programmes) and the checks of the options every job
takes. Imports nothing of ``tractor_sil``."""
