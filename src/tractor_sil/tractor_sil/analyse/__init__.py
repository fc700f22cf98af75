"""The analysis floor: what a run or a bag measured (metrics, field metrics, checks), its figures,
``report`` and ``replay`` of any bag, and the tractor's identification from an excitation bag.
Imports ``record`` and ``config``; never the runner."""
