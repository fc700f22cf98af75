"""Tuning: a study beside sweeps, on the same engine -- Optuna proposes gains, the sweep evaluates
them on the SPEC's worlds, a journal keeps the study.

A tuning SPEC (docs/tuning.md) names the controller, the ``controller_node`` parameters to tune
with their ranges, the evaluation worlds (a sweep SPEC's keys: scenarios, realism profiles,
Monte-Carlo draws, seeded repeats) and an objective over the runs of a trial (a weighted sum of
mean / median / max / pNN of metrics columns, plus penalties for missed goals and failed checks).

The trials run one after another; each trial's runs go to the sweep engine at once (local
workers or a Dask cluster), so the workers share a trial's runs. The sampler of trial ``n`` is
seeded from (SPEC seed, ``n``) and sees the finished trials in the journal, so a study is the
same on one worker, two or a cluster, and a study resumed after a kill goes on exactly as it
would have: the trial that was running is evaluated again with the parameters it was given.
A trial with a run error is pruned with the error as its reason. Then the best gains and the
defaults are evaluated on held-out seeds (and draws) the search never saw.

The modules, each importing only those above it in this list (and ``tractor_sil.study.sweep``,
which never imports them):

- ``spec``: the tuning SPEC -- ``TunedParameter``, ``Term``, ``Objective``, ``TuneSpec`` and
  ``load_tune_spec`` (the evaluation and held-out worlds are sweep SPECs);
- ``outputs``: what a study leaves in its folder -- trials.csv, tuned.yaml
  (``tuned_parameter_file``), heldout.csv, history.png, importance.png, summary.md
  (``summary_markdown``);
- ``study``: the study itself -- ``score`` (the objective of a trial's rows), the seeded samplers
  and the Optuna journal, ``run_study`` (trials, resume, held-out validation of the best gains
  and the defaults: ``held_out``, ``default_gains``), ``JOURNAL``.

Names are imported from the module that defines them; this package re-exports nothing.
"""
