"""Sweeps: grid and Monte-Carlo studies of many runs, on local worker processes or a Dask cluster.

A SPEC file (docs/sweeps.md) names the axes -- scenarios, controllers, models, realism
profiles, parameter overrides as lists (a grid) or distributions (Monte-Carlo), initial-pose
perturbations -- and a number of seeded repeats. ``plan`` expands it into runs, each
identified by its coordinates and seed, with every random draw made from the spec's seed and the
run's index: the same SPEC gives the same runs, row for row, whatever the worker count or engine.

The engines are existing ones: :class:`concurrent.futures.ProcessPoolExecutor` on this machine
(no server), or Dask distributed (``--scheduler tcp://HOST:PORT``: its futures,
``as_completed`` and ``retries`` for lost workers). A run that raises becomes a row with its
error; rows are appended to ``results.csv`` as runs finish, so a killed sweep keeps what it
finished and ``--resume`` runs only the rest.

The modules, each importing only those above it in this list:

- ``spec``: the SPEC file and its runs -- the results columns (``COLUMNS``, ``FIGURES``), the
  statuses, ``Thresholds``, ``SweepSpec``, ``RunSpec``, ``load_spec`` and ``plan``;
- ``runs``: one run, what a worker does -- ``execute`` (a ``RunSpec`` to its results row);
- ``engines``: where the runs run -- ``local_engine``, ``pooled_engine`` (spawned worker
  processes) and ``dask_engine`` (a Dask cluster);
- ``summary``: the summary of a sweep's rows -- ``group_axes``, ``summarise``, ``write_summary``
  (summary.md, results.parquet, summary.png);
- ``results``: a sweep into its folder -- ``run_sweep`` (results.csv as runs finish,
  ``--resume``, then the summary), ``read_results``, ``SweepOutcome``.

Names are imported from the module that defines them; this package re-exports nothing.
"""
