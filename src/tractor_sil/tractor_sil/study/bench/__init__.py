"""``tractor-sil bench``: accuracy of every controller on every scenario, and the speed figures,
measured in one run on one machine, with the targets of the improved mode checked plainly.

One module per section, each with what it measures, its targets and its lines of the page
(docs/benchmarks.md):

- ``accuracy``: every scenario x controller x blend mode, noise-free; the comparison with the paper;
- ``realism``: the same under the ``rtk`` and ``field`` profiles;
- ``identification``: known tractors recovered by ``tractor-sil identify``, the intervals' coverage;
- ``interfaces``: the plant driven through each command interface;
- ``speed``: the runner's real-time factor, the fuzzy inference against scikit-fuzzy, the process
  overhead, a plant step; with ``sweeps`` (a sweep's scaling, a tuning study's wall time) and
  ``time_shares`` (where the runner's time goes);
- ``fields`` (measured) and ``field_report`` (its targets and page): plans, tracking, K-turns,
  planning time, a long field run.

``common`` holds what they share (``Target``, ``machine()``, the scenarios); ``sections`` the
registry (``SECTIONS``, the orders of the targets and of the page); ``run`` runs them all
(``run_bench``) and writes the page (``markdown``).
"""
