"""The study floor: many runs at once (sweeps on local workers or Dask, Optuna tuning), the bench
and the docs' figures. Imports ``run`` and every floor below it."""
